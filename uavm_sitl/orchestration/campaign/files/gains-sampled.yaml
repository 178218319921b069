# The gains of eq. (26) drawn at random (a log-uniform K_d), the wall's stiffness too: a
# sampled study where a grid would be too large. The same file draws the same cases (seed).
version: 1
name: gains-sampled
description: "Task 1, 40 draws of K_p, K_d and the wall's stiffness"
scenarios: [wall]
duration_s: 30
params: {SIM_SENSED: 0}
sample:
  n: 40
  seed: 1
  params:
    EE_KP_T: {uniform: [50, 300]}
    EE_KD_T: {loguniform: [3, 30]}
    ENV_WALL_K: {loguniform: [300, 30000]}
figure:
  x: EE_KP_T
  y: EE_KD_T
  metrics: [max_uav_position_deviation_m, max_contact_force_N]
