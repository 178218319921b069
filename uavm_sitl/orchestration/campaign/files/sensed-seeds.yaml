# Task 1 on the sensed chain (SIM_SENSED: 1: sensors, estimator, actuator limits) over the
# seeds of its noise: does the paper's claim survive the noise, and how much energy does the
# passivity observer see the noise inject (min_E_obs_z_margin_J, pc_z_active_steps)?
version: 1
name: sensed-seeds
description: "Task 1 on the sensed chain over 16 noise seeds"
scenarios: [wall]
duration_s: 60
params: {SIM_SENSED: 1}
seeds: 16
figure:
  x: SIM_SEED
  metrics: [max_uav_position_deviation_m, min_E_obs_z_margin_J, pc_z_active_steps]
