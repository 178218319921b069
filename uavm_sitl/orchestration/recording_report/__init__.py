"""``uavm-sitl report RECORDING --out DIR``: the paper-style figure and metrics.json from a recorded flight.

``uavm-sitl report flight.mcap --out runs/flight [--scenario wall|free-flight|springs]
[--duration S] [--run N] [--set KEY=VALUE ...] [--json]`` reads a recording of ``uavm-gcs record``
(complete or cut by a crash, :func:`gcs.recording.read_recording`), rebuilds the
columns of :mod:`uavm_sitl.orchestration.simulate` on the vehicle's 1 kHz step grid and writes
what ``uavm-sitl scenario`` writes, through the same code
(:func:`uavm_sitl.orchestration.report.compute_metrics`, :func:`uavm_sitl.orchestration.report.write_outputs`):
``metrics.json`` (the same keys), ``timeseries.npz`` and ``<scenario>.png``; plus
``recording.json``, which says where every column came from.

Where the columns come from (one vehicle run; ``--run``, default the run with the
most Zenoh samples):

- **the step grid**: the control steps present on all three Zenoh keys, from the
  scenario's origin (below) to the last one; a step missing on a key (a dropped
  sample) takes the previous step's value and is counted in ``recording.json``.
- **exact, every step, from Zenoh**: ``force_*`` (arm/wrench, {g} ENU), the PO/PC
  columns and the port energies (passivity).
- **from MAVLink, interpolated in simulation time** between the samples'
  ``time_boot_ms`` (each sample is the vehicle's state at the start of that step;
  held before the first and after the last): the poses by cubic Hermite
  interpolation through the samples *and their rates*, which the telemetry carries
  (angles unwrapped first): ``uav_{x,y,z}_m`` with the velocity (LOCAL_POSITION_NED
  at 30 Hz, NED -> ENU), the attitude with its RPY rates from the body rates
  (ATTITUDE at 50 Hz, NED/FRD -> ENU/FLU by :mod:`uavm_sitl.contracts.protocol.frames`' rules:
  roll kept, pitch negated, yaw = pi/2 - yaw), ``ee_*`` = x_e with xdot_e
  (UAVM_EE_STATE at 50 Hz, {f} FLU), ``q*_rad`` with the joint rates
  (UAVM_ARM_JOINT_STATE at 10 Hz); the velocities and body rates linearly
  (``uav_v*_body_mps`` = gR_f^T v); the commanded joint torques held. Then
  ``ee_world_*`` = r_f + gR_f x_e.
- **the end-effector set-point x_e^des**, which no message carries, is solved
  from eq. (26): at every UAVM_EE_STATE sample (50 Hz) the Zenoh command wrench of
  the same step gives eta_m = T^T (K_p (x_e^des - x_e) - K_d xdot_e), so x_e^des =
  x_e + K_p^-1 (T^-T eta_m + K_d xdot_e) (float32 telemetry: ~1e-6 m). A change
  between two samples is placed at the step where eta_m jumps (the set-point acts
  from that step on), and x_e^des is piecewise constant in between (the median of
  its samples). ``spring_energy_J`` = 1/2 e^T K_p e follows.
- **the UAV set-point**: POSITION_TARGET_LOCAL_NED where the recording has it
  (held), else the scenario's schedule, which for the paper's scenarios is "hold
  the hover point" (wall, springs) or the step to +(10, 10, 10) m (free flight).
- ``E_z_budget_J``, ``E_w_budget_J``: PO_EZ0 and PO_EW0; ``sigma_min_J_eq``: the
  smallest singular value of J_eq (Pinocchio, the vehicle's model) of the
  interpolated joint angles every 10 steps, linear in between. Parameters (these, K_p, K_d, SIM_DT): ``--set``,
  else the PARAM_VALUEs in the recording (if a client read them), else the defaults.
- not in the telemetry, so absent from ``timeseries.npz``: ``f_th_N``,
  ``tau_uav_*_Nm``; the PO budgets do not include the set-point credit of a UAV
  set-point change (PO_SP_CREDIT), so ``E_z0_J`` of a free flight differs.

``wall_time_s`` in metrics.json is the wall-clock span of the series (the
recorder's reception times), so ``real_time_factor`` is the speed it was flown at.

The scenario's origin, time 0 of the series, is the step where the scenario's
end-effector set-point step acted (the first detected change to within 1 cm and
0.01 rad of the scenario's x_e^des, else the first change), less the scenario's
``ee_step_time_s`` (15 s for free flight, 0 otherwise); positions are relative to
the UAV's position there (its hover point), so the metrics compare with
``uavm-sitl scenario``. Without any detected change the series starts at the
first recorded step. The series ends ``--duration`` after the origin (default the
scenario's own duration, 60 s for the wall), at the next change of x_e^des after
that step (a mission that goes on to land stows the arm first), or at the end of
the run, whichever comes first. The scenario, if not given, is inferred from the
contact force: none -> free-flight, along x of {g} only -> wall, else springs.

One concept per module:

- :mod:`.reading`        the recording as arrays: the run, the Zenoh step grid, the MAVLink streams
- :mod:`.angles`         rotation matrices, RPY rates, wrapping, the ATTITUDE frame conversion
- :mod:`.interpolation`  MAVLink samples onto the step grid (Hermite, linear, held)
- :mod:`.setpoint`       x_e^des solved from eq. (26) and placed on the grid
- :mod:`.window`         the scenario (inferred), the series' origin and end
- :mod:`.series`         :func:`build_series`: the columns and their provenance (I/O-free)
- :mod:`.make`           :func:`make_report`: read, build, write the files
- :mod:`.command`        ``uavm-sitl report``: :func:`register`, :func:`run_report`
"""

from uavm_sitl.orchestration.recording_report.angles import attitude_enu_flu, pose_error
from uavm_sitl.orchestration.recording_report.command import register, run_report
from uavm_sitl.orchestration.recording_report.interpolation import (
    hermite,
    hold,
    interpolate,
    interpolate_angles,
    interpolate_pose,
)
from uavm_sitl.orchestration.recording_report.make import make_report, report_params, sigma_min_J_eq
from uavm_sitl.orchestration.recording_report.reading import RunData, Stream, choose_run, run_data
from uavm_sitl.orchestration.recording_report.series import (
    INTERPOLATION,
    NOT_IN_TELEMETRY,
    SIGMA_EVERY_ROWS,
    ReportSeries,
    build_series,
)
from uavm_sitl.orchestration.recording_report.setpoint import (
    SETPOINT_CHANGE_TOL,
    Gains,
    SetpointChange,
    ee_setpoint_on_grid,
    solve_ee_setpoint,
)
from uavm_sitl.orchestration.recording_report.window import (
    MATCH_ANGLE_RAD,
    MATCH_POSITION_M,
    infer_scenario,
    origin_row,
    window_end,
)

__all__ = ["INTERPOLATION", "MATCH_ANGLE_RAD", "MATCH_POSITION_M", "NOT_IN_TELEMETRY", "SETPOINT_CHANGE_TOL",
           "SIGMA_EVERY_ROWS", "Gains", "ReportSeries", "RunData", "SetpointChange", "Stream", "attitude_enu_flu",
           "build_series", "choose_run", "ee_setpoint_on_grid", "hermite", "hold", "infer_scenario", "interpolate",
           "interpolate_angles", "interpolate_pose", "make_report", "origin_row", "pose_error", "register",
           "report_params", "run_data", "run_report", "sigma_min_J_eq",
           "solve_ee_setpoint", "window_end"]  # fmt: skip
