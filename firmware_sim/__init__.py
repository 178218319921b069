"""The vehicle: ``core/`` (I/O-free model, dynamics, controllers, autopilot) and ``io/`` (the
``firmware-sim`` node, MAVLink, Zenoh, the flight log) around it.
"""
