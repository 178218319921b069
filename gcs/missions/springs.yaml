# The paper's Task 2 (Fig. 7, Section IV): the end-effector held by x, y, z springs.
#
# Vehicle: firmware-sim --env springs  (it starts hovering at (0, 0, 3) m, facing east).
# Switch it to AUTO.MISSION. The UAV keeps its set-point; the end-effector set-point steps to
# (0.6, 0.3, -1.0) m in {f} against three springs of ENV_SPRING_K each and is held for the
# scenario's 90 s.
version: 1
name: springs
description: "Paper Task 2 (Fig. 7): end-effector set-point (0.6, 0.3, -1.0) m in {f} against x, y, z springs, held 90 s."
frame: enu
vehicle:
  params: {EE_KP_T: 100, EE_KP_R: 100, EE_KD_T: 10, EE_KD_R: 10}
  requires: {ENV_SPRING_K: 1000}
items:
  - ee: {x: 0.6, y: 0.3, z: -1.0, roll_deg: 0, pitch_deg: 0, yaw_deg: 0, hold_s: 90}
