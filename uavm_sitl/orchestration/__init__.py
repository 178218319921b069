"""Orchestration: the ``uavm-sitl`` command line, the paper's scenarios run in-process, the
benchmark, the demo, the soak, the recording report and the ``uavm_vehicle`` pytest plugin.

The top layer: it may import every other layer (the vehicle and the ground client included);
nothing imports it.
"""
