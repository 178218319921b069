# The paper's Task 1 (Fig. 6, Section IV): the end-effector pushed into a wall.
#
# Vehicle: firmware-sim --env wall  (it starts hovering at (0, 0, 3) m, facing east, the arm
# at x_e = (0.3, 0, -0.75) m in {f}); the wall is the plane east = ENV_WALL_X = 0.4 m.
# Switch it to AUTO.MISSION. The UAV keeps its set-point (where it hovers) throughout; the
# end-effector set-point steps 0.6 m forward, 0.2 m into the wall, and is held for the
# scenario's 60 s. The compliance controller (eq. 26) presses against the wall with
# K_p (0.6 - 0.4) = 20 N while the UAV is pushed back and pitches.
version: 1
name: wall
description: "Paper Task 1 (Fig. 6): end-effector set-point 0.2 m inside a wall at global x = 0.4 m, held 60 s."
frame: enu
vehicle:
  params: {EE_KP_T: 100, EE_KP_R: 100, EE_KD_T: 10, EE_KD_R: 10}  # the paper's compliance gains, set before the upload
  requires: {ENV_WALL_X: 0.4, ENV_WALL_K: 1000}                      # fixed at the vehicle's start: checked, not set
items:
  - ee: {x: 0.6, y: 0, z: -0.75, roll_deg: 0, pitch_deg: 0, yaw_deg: 0, hold_s: 60}
