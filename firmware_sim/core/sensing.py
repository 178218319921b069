"""The sensed chain: sensors measure the truth, the estimator fuses them, the controllers read the result.

No I/O, no clock. :class:`SensedChain` is what :class:`~firmware_sim.core.vehicle.Vehicle`
holds when it samples sensors (``SIM_SENSED = 1``, or the node's telemetry when ideal).
Each step, :meth:`SensedChain.update` takes the plant's :class:`~firmware_sim.core.sensors.readings.Truth`,
samples the sensors that are due, and (with ``estimate=True``) feeds the estimator; then
:meth:`SensedChain.controller_state` is the (q, v) the controllers' kinematics run on:

- the fuselage from the estimator: position and attitude, the velocity turned into {f},
  the angular rate the gyro's less its estimated bias;
- the arm from the encoders: quantised angles and the drive's velocity estimate (the arm's
  controller uses encoder-based joint states, as the LWR 4's own).

With ``estimate=False`` the sensors are exact (noise-free, no bias, no latency) and only
feed telemetry; the controllers read the truth and :meth:`controller_state` is not used.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from numpy.typing import NDArray

from firmware_sim.core.estimation.config import EstimatorConfig
from firmware_sim.core.estimation.ekf import Estimator
from firmware_sim.core.estimation.status import Estimate, EstimatorStatus
from firmware_sim.core.sensors.readings import SensorReadings, Truth
from firmware_sim.core.sensors.suite import SensorSuite

Array = NDArray[np.float64]

#: s: the estimator's health is evaluated this often (at fixed steps, so the flight stays deterministic);
#: its readers are 1-5 Hz telemetry, the pre-arm checks and the position-loss failsafe.
STATUS_PERIOD_S = 0.05


class SensedChain:
    """The vehicle's sensors and estimator, stepped once per control step."""

    def __init__(
        self,
        params: Mapping[str, float],
        dt: float,
        home_alt_amsl_m: float,
        truth: Truth,
        quaternion: tuple[float, float, float, float],
        estimate: bool = True,
    ) -> None:
        """``truth`` and ``quaternion`` (xyzw of gR_f): the start, where the estimator is aligned (as at rest on the ground)."""
        self.sensors = SensorSuite(params, dt, int(params["SIM_SEED"]), home_alt_amsl_m, ideal=not estimate)
        self.estimator: Estimator | None = None
        self._q_m, self._qdot_m = truth.q_m, truth.qdot_m
        self._status: EstimatorStatus | None = None
        if estimate:
            config = EstimatorConfig.from_params(params, world_declination_deg=params["SIM_MAG_DECL"])
            self.estimator = Estimator.at_pose(
                config, self.sensors.imu_period * dt, truth.t, truth.r_f, quaternion, truth.v_g, home_alt_amsl_m
            )
            self._status_steps = max(1, round(STATUS_PERIOD_S / dt))

    def update(self, step: int, truth: Truth) -> SensorReadings:
        """Sample the sensors due at ``step`` (the vehicle's step counter) and fuse them; this step's readings."""
        readings = self.sensors.sample(step, truth)
        estimator = self.estimator
        if estimator is not None:
            estimator.update(readings)
            encoders = readings.encoders
            if encoders is not None:
                self._q_m, self._qdot_m = encoders.q_m, encoders.qdot_m
            if self._status is None or step % self._status_steps == 0:
                self._status = estimator.status(truth.t)
        return readings

    def estimate(self) -> Estimate:
        """The estimator's current state (ValueError when the chain only samples for telemetry)."""
        estimate = None if self.estimator is None else self.estimator.estimate()
        if estimate is None:
            raise ValueError("this chain runs no estimator (ideal sensing)")
        return estimate

    def status(self) -> EstimatorStatus:
        """The estimator's health, as of its last evaluation (ValueError when the chain only samples for telemetry)."""
        if self._status is None:
            if self.estimator is None:
                raise ValueError("this chain runs no estimator (ideal sensing)")
            self._status = self.estimator.status(0.0)
        return self._status

    def controller_state(self) -> tuple[Array, Array]:
        """(q, v) as Pinocchio's free-flyer configuration and velocity, from the estimate and the encoders."""
        values = None if self.estimator is None else self.estimator.body_values()
        if values is None:
            raise ValueError("this chain runs no estimator (ideal sensing)")
        n = 7 + len(self._q_m)
        state = np.array((*values[:7], *self._q_m, *values[7:], *self._qdot_m))  # one allocation for both
        return state[:n], state[n:]
