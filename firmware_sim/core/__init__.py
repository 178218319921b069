"""The vehicle core: model, kinematics, dynamics, environment, ground, battery, land detector, the
paper's controllers (``control/``) and the autopilot (``flight/``).

No I/O and no clock: it imports the contracts only, never pymavlink, zenoh, sockets or time.
"""
