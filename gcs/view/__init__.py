"""The 3D view of the UAV-M (Rerun) and its offline files: the scene, the time series, the writers.

:mod:`gcs.view.robot` reads the robot description (no Rerun); :mod:`gcs.view.scene` and
:mod:`gcs.view.series` log to a Rerun recording stream and import ``rerun`` only when called.
"""
