"""The vehicle's I/O around the core: the node (one loop, one clock), the MAVLink services, the
Zenoh publisher and the flight log. Imports the core, the contracts and the transport.
"""
