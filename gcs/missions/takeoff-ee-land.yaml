# A ground-start flow: take off, fly 2 m east, move the end-effector and hold, fly back, land.
#
# Vehicle: a firmware-sim standing on the ground (armed before AUTO.MISSION). On a vehicle
# that starts hovering the takeoff completes at once (it is already above 3 m - NAV_ACC_RAD).
# After the landing the vehicle stows its arm and disarms (COM_DISARM_LAND).
version: 1
name: takeoff-ee-land
description: "Take off to 3 m, fly 2 m east at 1 m/s, an end-effector set-point held 2 s, hold 3 s, fly back, land."
frame: enu
defaults: {radius_m: 0.3}      # acceptance radius of every waypoint below
items:
  - takeoff: {alt: 3}                                   # m above home, where the vehicle stands
  - speed: {m_s: 1}                                     # horizontal speed of the flights that follow
  - waypoint: {x: 2, y: 0, z: 3, yaw_deg: 0, hold_s: 1} # 2 m east, facing east
  - ee:                                                 # x_e^des in {f} (FLU), reachable from the flight pose
      x: 0.45
      y: 0.05
      z: -0.7
      pitch_deg: 5.7                                    # tool x axis tilted 5.7 deg down
      hold_s: 2
  - hold: {s: 3}                                        # here, at the waypoint's 3 m
  - speed: {m_s: default}                               # back to the vehicle's default (the paper's set-point steps)
  - waypoint: {x: 0, y: 0, z: 3}
  - land: {}                                            # here
