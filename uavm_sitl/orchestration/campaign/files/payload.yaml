# An unknown tool payload: the plant carries SIM_PAYLOAD_M kg in the tool frame, the
# controllers' model (their mass, CoM and g(q) of eqs. 15-17 and 26) assumes CTRL_PAYLOAD_M:
# 0 (they know of none) or -1 (they know the plant's). Free flight, Fig. 5: where do the
# end-effector and the UAV end, and do they still converge?
version: 1
name: payload
description: "Free flight with a tool payload the controllers do not know (CTRL_PAYLOAD_M 0) or know (-1)"
scenarios: [free-flight]
duration_s: 50
params: {SIM_SENSED: 0, SIM_PAYLOAD_Z: 0.05}
grid:
  SIM_PAYLOAD_M: [0, 0.5, 1, 2, 3, 5, 7]
  CTRL_PAYLOAD_M: [0, -1]
figure:
  x: SIM_PAYLOAD_M
  y: CTRL_PAYLOAD_M
  metrics: [final_ee_position_error_m, final_uav_position_error_m, final_pitch_rad]
