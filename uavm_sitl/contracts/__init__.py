"""Contracts: what the vehicle and the ground side both apply, declared once.

The lowest layer: it imports nothing else of the project. Parameters (the registry with units,
bounds and sources), errors, the MAVLink and Zenoh protocol (dialect, frames, PX4 modes, codecs,
mission items, signing primitives), geodesy (the home and local ENU <-> WGS-84), limits, stream
rates and rotations.
"""
