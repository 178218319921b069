"""Transport shared by the vehicle and the ground client: the Zenoh client and its access control,
the PX4 port layout, the Zenoh router. Imports the contracts only.
"""
