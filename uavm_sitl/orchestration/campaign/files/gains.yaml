# The compliance gains of eq. (26) around the paper's (K_p = 100 N/m, K_d = 10 N s/m):
# how hard does the end-effector press on the paper's wall, how far is the UAV pushed back,
# how much energy does the port between arm and UAV carry, and does the PC have to act?
version: 1
name: gains
description: "Task 1 over the compliance gains K_p x K_d of eq. (26)"
scenarios: [wall]
duration_s: 60
params: {SIM_SENSED: 0}
grid:
  EE_KP_T: [50, 75, 100, 150, 200, 300]
  EE_KD_T: [3, 10, 30]
figure:
  x: EE_KP_T
  y: EE_KD_T
  metrics: [max_uav_position_deviation_m, max_contact_force_N, max_port_energy_J]
