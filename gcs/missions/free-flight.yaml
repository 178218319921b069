# The paper's free-flight simulation (Fig. 5, Section IV): asymptotic stability during free flight.
#
# Vehicle: firmware-sim --env none  (it starts hovering, --start hover, SIM_HOVER_ALT = 3 m above
# home, facing east), then switch it to AUTO.MISSION. No takeoff: the vehicle is already flying.
#
# The paper steps the UAV set-point by (10, 10, 10) m at t = 0 and the end-effector set-point
# x_e^des from (0.3, 0, -0.75) to (-0.5, 0, -0.75) m at t = 15 s (uavm_sitl/orchestration/scenarios.py).
# A mission moves on when an item completes, not at a clock time: the UAV arrives within
# NAV_ACC_RAD (0.3 m) about 12 s after the step, so holding 3 s there puts the end-effector
# step at about 15 s; the end-effector item then holds the rest of the 50 s run.
version: 1
name: free-flight
description: "Paper Fig. 5: UAV set-point step of (10, 10, 10) m, then an end-effector step of -0.8 m along x of {f}."
frame: enu                     # x east, y north, z up; metres from home
vehicle:
  requires: {SIM_HOVER_ALT: 3}  # the step below is from the hover point 3 m above home
items:
  - waypoint: {x: 10, y: 10, z: 13, yaw_deg: 0, hold_s: 3}
  - ee: {x: -0.5, y: 0, z: -0.75, roll_deg: 0, pitch_deg: 0, yaw_deg: 0, hold_s: 35}
