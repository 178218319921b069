"""Transport shared by the vehicle and the ground client: the Zenoh client, its access control and its
transport limits, the PX4 port layout, the Zenoh router. Imports the contracts only.
"""
