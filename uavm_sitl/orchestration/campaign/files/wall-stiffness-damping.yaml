# Over which walls does Task 1 (Fig. 6) hold? The paper flies one wall (1000 N/m, no damping);
# here the wall's stiffness runs from 10^2 to 10^5 N/m against its damping, the paper's gains
# and ideal sensing (its assumption) kept. Claims to watch: the UAV is pushed back a bounded
# distance and settles (max_uav_position_deviation_m, final_pitch_rad), the contact force
# stays bounded (max_contact_force_N, how often it bounces: contact_onsets), and where the
# passivity controller has to act (a dot in the maps).
version: 1
name: wall-stiffness-damping
description: "Task 1 over wall stiffness 1e2..1e5 N/m x wall damping"
scenarios: [wall]
duration_s: 60
params: {SIM_SENSED: 0}
grid:
  ENV_WALL_K: {from: 100, to: 100000, n: 7, scale: log}
  ENV_WALL_D: [0, 20, 100, 500]
figure:
  x: ENV_WALL_K
  y: ENV_WALL_D
  metrics: [max_uav_position_deviation_m, max_contact_force_N, contact_onsets, final_pitch_rad]
