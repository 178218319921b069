"""The vehicle's MAVLink side: everything between the UDP sockets and :class:`~firmware_sim.core.vehicle.Vehicle`.

One concept per module; :mod:`firmware_sim.io.node` wires them together.

- :mod:`.clock`          simulation clock (the one clock) and wall-time pacing (``--speed``)
- :mod:`.link`           one UDP MAVLink link: bound local port, learned peer, capped non-blocking input
- :mod:`.offboard`       SET_POSITION_TARGET_LOCAL_NED decoded into an offboard set-point
- :mod:`.mission_service` the mission protocol (upload, download, clear, set current)
- :mod:`.messages`       telemetry messages built from the vehicle state (NED/FRD at the edge)
- :mod:`.telemetry`      per-link message scheduler in simulation time (SET_MESSAGE_INTERVAL)
- :mod:`.commands`       COMMAND_LONG / COMMAND_INT -> COMMAND_ACK
- :mod:`.params_service` the parameter protocol over the whole registry
- :mod:`.live_params`    how a parameter change reaches the running controllers
"""
