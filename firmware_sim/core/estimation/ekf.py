"""The error-state EKF (PX4 EKF2's structure; Solà, "Quaternion kinematics for the error-state Kalman filter", 2017).

One step of the vehicle: :meth:`Estimator.update` with the step's :class:`SensorReadings`, then
:meth:`Estimator.estimate` (the state the controllers use) and, when wanted,
:meth:`Estimator.status` (the health, the pre-arm checks). Frames and units as
:mod:`firmware_sim.core.sensors.readings`: {g} ENU, {f} FLU, SI.

* Nominal state (:mod:`.strapdown`): r_f, v_g, q = gR_f, b_a, b_g, propagated at the IMU rate on
  floats; the IMU sample at t is held over [t, t_next] (zero-order hold), so after the sample of
  step k the state is that of the start of step k.
* Error state and covariance (:mod:`.covariance`): 15 states (dr, dv, dtheta in {g}, db_a,
  db_g), predicted every EKF2_PREDICT_US (10 steps of 1 ms) with the accumulated delta velocity.
  A measurement is fused when it arrives, with P as of the last prediction (at most one period
  old: PX4 fuses at its prediction steps alike); the correction goes into the current state.
* GPS (position and velocity, 3-D): the fix is valid at its ``t``, delivered later; the
  innovation is against the state at ``t`` (:mod:`.history`) and the correction is applied
  now. The GPS is the height reference; the barometer is fused as a second height with its
  offset learnt outside the filter (:mod:`.height_bias`). When the horizontal aiding has been
  lost longer than EKF2_NOAID_TOUT and a good fix fails the gate, position and velocity are
  reset to the fix (PX4's reset after a long outage).
* Magnetometer: heading fusion (one scalar, as EKF2's magnetic heading fusion, not the 3-axis
  field): the field rotated into {g} by the estimate, m_g = R m_f, should point to magnetic
  north, at the horizontal angle pi/2 - decl; the innovation is
  wrap(pi/2 - decl - atan2(m_g,y, m_g,x)) and, as R_true = Exp(dtheta) R, its H row on dtheta is
  (-m_x m_z / h^2, -m_y m_z / h^2, 1) with h^2 = m_x^2 + m_y^2: the yaw error, plus the tilt
  error seen through the field's inclination (left out, a 64 deg inclination makes the filter
  overconfident in tilt and yaw: 4-6 sigma errors after 7 s of dead reckoning).
* Injection: the correction dx is added to the nominal state (q <- Exp(dtheta) (x) q) and the
  error reset; the reset's Jacobian, I + [dtheta/2]x, is taken as I (as PX4 does).
* Gates: a group (GPS horizontal position, GPS vertical position, GPS velocity, baro, heading)
  is fused only if every component's test ratio y^2 / (gate^2 s) is at most 1 (as EKF2).
* Garbage: a sample with a non-finite or physically absurd value is refused before any gate
  and flagged (:mod:`.health`); an update that would put a non-finite number into the state or
  the covariance is undone. The IMU's last good sample is held through a refused one.

Cost per 1 ms step (CPU time, ``timeit`` with ``time.process_time``, on the 2-core development
machine under load, where ``Vehicle.step`` costs 165-177 us): 10.6 us for the IMU step and
:meth:`Estimator.estimate` (the covariance prediction, 19 us every 10 steps, included); 15.7 us
with the sensor models' rates (GPS 8 Hz, barometer 20 Hz, magnetometer 50 Hz; a fusion costs
30-40 us of numpy). :meth:`Estimator.status` (26 us) builds its record on demand: call it at the
telemetry rate, not every step.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from firmware_sim.core.estimation.alignment import Alignment
from firmware_sim.core.estimation.checks import preflight_failures
from firmware_sim.core.estimation.config import EstimatorConfig
from firmware_sim.core.estimation.covariance import ACC_BIAS, ATT, GYR_BIAS, N_STATES, POS, VEL, Array, ErrorCovariance
from firmware_sim.core.estimation.health import SensorMonitor
from firmware_sim.core.estimation.height_bias import HeightBias
from firmware_sim.core.estimation.history import StateHistory
from firmware_sim.core.estimation.status import Estimate, EstimatorStatus
from firmware_sim.core.estimation.strapdown import DV, STEPS, Quat, Strapdown
from firmware_sim.core.sensors.readings import (
    BaroSample,
    GpsSample,
    ImuSample,
    MagSample,
    SensorKind,
    SensorReadings,
    Vec3,
)
from uavm_sitl.contracts.rotations import quaternion_rows

# Beyond these a sample is garbage, not a measurement (m/s^2, rad/s, m, m/s, m, gauss): twice the full
# scale of an IMU (BMI088: 24 g, 2000 deg/s), a GPS position farther than the Earth's size, a speed
# no multicopter flies, an altitude outside the atmosphere, a field far outside the Earth's 0.25-0.65 G.
ACC_ABSURD2 = (50.0 * 9.81) ** 2
GYR_ABSURD2 = 70.0**2
GPS_POS_ABSURD = 1.0e7
GPS_VEL_ABSURD = 500.0
BARO_ALT_ABSURD = 1.0e5
MAG_MIN, MAG_MAX = 0.01, 20.0
MAG_HORIZ_MIN = 0.02  # gauss: a weaker horizontal field gives no heading
IMU_DT_MAX = 0.1  # s, a longer gap is integrated as this long
CLOCK_JUMP_MAX = 10.0  # s, a sample time further ahead than this is not believed (it does not move the clock)
ALIGN_SAMPLES = 200  # IMU samples averaged by the alignment from samples
GPS_VERT_AID_FOR_BIAS = 1.0  # s: the baro offset is learnt only while the GPS height was fused this recently


def _finite_norm_at_most(v: Vec3, limit: float) -> bool:
    """|v|^2 <= limit^2 (False for NaN and inf: a comparison with NaN is False)."""
    return v[0] * v[0] + v[1] * v[1] + v[2] * v[2] <= limit * limit


def _wrap(angle: float) -> float:
    return math.atan2(math.sin(angle), math.cos(angle))


class Estimator:
    """The estimator of one vehicle: give it every step's readings, ask it for the estimate and the status.

    ``Estimator(config, imu_period)`` aligns itself from the first samples (:mod:`.alignment`: the
    vehicle still on the ground for ``ALIGN_SAMPLES`` IMU samples, a magnetometer sample and a GPS
    fix passing EKF2_REQ_*); ``Estimator.at_pose(...)`` starts from a known state (the vehicle's
    start pose, as a ground alignment gives it), with small position, velocity and attitude
    uncertainties and PX4's initial bias uncertainties. ``home_alt_amsl`` (m) is subtracted from
    the barometer's altitude; without it the first barometer sample defines the offset.
    """

    def __init__(self, config: EstimatorConfig, imu_period: float, home_alt_amsl: float | None = None) -> None:
        self.config = config
        self._predict_steps = max(1, round(config.predict_period / imu_period))
        self._home_alt = home_alt_amsl
        self._nav: Strapdown | None = None
        self._cov: ErrorCovariance | None = None
        self._alignment: Alignment | None = Alignment(ALIGN_SAMPLES, config.mag_declination)
        self._history = StateHistory(config.history_length, self._predict_steps * imu_period)
        q_unit = np.zeros(N_STATES)
        q_unit[VEL : VEL + 3] = config.acc_noise**2
        q_unit[ATT : ATT + 3] = config.gyr_noise**2
        q_unit[ACC_BIAS : ACC_BIAS + 3] = config.acc_b_noise**2
        q_unit[GYR_BIAS : GYR_BIAS + 3] = config.gyr_b_noise**2
        self._q_unit = q_unit  # times T^2 is Q per prediction (PX4's convention, :mod:`.config`)
        self._monitors = {kind: SensorMonitor() for kind in SensorKind}
        self._mon_accel = self._monitors[SensorKind.ACCEL]
        self._mon_gyro = self._monitors[SensorKind.GYRO]
        self._stuck_repeats = config.stuck_samples - 1
        self._now = 0.0
        self._t_imu: float | None = None
        self._f_held: Vec3 = (0.0, 0.0, config.gravity)
        self._w_held: Vec3 = (0.0, 0.0, 0.0)
        self._acc_repeats = 0
        self._gyr_repeats = 0
        self._last_accel: Vec3 | None = None
        self._last_gyro: Vec3 | None = None
        self._baro_bias: HeightBias | None = None
        self._last_horiz_aid: float | None = None
        self._last_vert_aid: float | None = None
        self._last_gps_vert: float | None = None
        self._gps_glitch = False
        self._gps_quality: str | None = "no fix yet"
        self._ratios = {"vel": 0.0, "pos_h": 0.0, "pos_v": 0.0, "mag": 0.0}
        self._cached: Estimate | None = None

    @classmethod
    def at_pose(
        cls,
        config: EstimatorConfig,
        imu_period: float,
        t: float,
        r_f: Vec3,
        quaternion: Quat,
        v_g: Vec3 = (0.0, 0.0, 0.0),
        home_alt_amsl: float | None = None,
        pos_sigma: float = 0.1,
        vel_sigma: float = 0.1,
        tilt_sigma: float = 0.02,
        yaw_sigma: float = 0.02,
    ) -> Estimator:
        """An estimator started at a known state (t in s, r_f m, quaternion xyzw of gR_f, v_g m/s; sigmas 1 sigma).

        The small default sigmas are for a known start pose (the simulation's); the biases start
        at zero with PX4's initial uncertainties (EKF2_ABIAS_INIT 0.2 m/s^2, EKF2_GBIAS_INIT 0.1 rad/s),
        the only large ones: nothing has measured them yet.
        """
        est = cls(config, imu_period, home_alt_amsl)
        sig = (pos_sigma, vel_sigma, tilt_sigma, yaw_sigma, config.init_acc_bias_sigma, config.init_gyr_bias_sigma)
        est._start(t, r_f, v_g, quaternion, sig)
        return est

    # --- the step ----------------------------------------------------------------------------
    def update(self, readings: SensorReadings) -> None:
        """Take one step's readings: IMU first (the prediction), then the aiding sensors."""
        if readings.imu is not None:
            self.predict_imu(readings.imu)
        if readings.gps is not None:
            self.fuse_gps(readings.gps)
        if readings.baro is not None:
            self.fuse_baro(readings.baro)
        if readings.mag is not None:
            self.fuse_mag(readings.mag)

    def estimate(self) -> Estimate | None:
        """The current estimate, None before the alignment."""
        nav = self._nav
        if nav is None:
            return None
        if self._cached is None:
            w = self._w_held
            r, v, q, ba, bg = nav.values()
            self._cached = Estimate(
                self._t_imu if self._t_imu is not None else self._now,
                r,
                q,
                v,
                (w[0] - bg[0], w[1] - bg[1], w[2] - bg[2]),
                ba,
                bg,
            )
        return self._cached

    def body_values(self) -> tuple[float, ...] | None:
        """The estimate as the controllers read it, flat: r_f (3), q xyzw (4), v_f = gR_f^T v_g (3), w_f (3); None before the alignment.

        The floats of :meth:`estimate` (v_f turned into {f}), without building the Estimate.
        """
        nav = self._nav
        if nav is None:
            return None
        r0, r1, r2, v0, v1, v2, qx, qy, qz, qw, _, _, _, b0, b1, b2 = nav.x[:DV].tolist()
        (a00, a01, a02), (a10, a11, a12), (a20, a21, a22) = quaternion_rows((qx, qy, qz, qw))
        w = self._w_held
        return (
            r0, r1, r2, qx, qy, qz, qw,
            a00 * v0 + a10 * v1 + a20 * v2, a01 * v0 + a11 * v1 + a21 * v2, a02 * v0 + a12 * v1 + a22 * v2,
            w[0] - b0, w[1] - b1, w[2] - b2,
        )  # fmt: skip

    @property
    def aligned(self) -> bool:
        """Whether the filter runs (aligned from the samples, or started at a pose)."""
        return self._nav is not None

    @property
    def covariance(self) -> Array:
        """A copy of the 15x15 error covariance (order: dr, dv, dtheta, db_a, db_g); zeros before the alignment."""
        return np.zeros((N_STATES, N_STATES)) if self._cov is None else self._cov.P.copy()

    # --- prediction ---------------------------------------------------------------------------
    def predict_imu(self, sample: ImuSample) -> None:
        """Propagate the nominal state over [t_prev, t] with the previous good sample; the covariance every period.

        The hot path (every step): plain floats, no numpy, the rare cases (garbage, alignment) aside.
        """
        t = sample.t
        accel, gyro = sample.accel, sample.gyro
        self._now = t
        self._cached = None
        mon_a, mon_g = self._mon_accel, self._mon_gyro
        mon_a.last_sample = mon_g.last_sample = t
        ax, ay, az = accel
        gx, gy, gz = gyro
        good_a = ax * ax + ay * ay + az * az <= ACC_ABSURD2  # False for NaN and inf too
        good_g = gx * gx + gy * gy + gz * gz <= GYR_ABSURD2
        self._watch_stuck(accel, gyro)
        if not (good_a and good_g) or mon_a.garbage or mon_g.garbage:
            self._imu_garbage(t, good_a, good_g)
        nav = self._nav
        if nav is None:
            if good_a and good_g and self._alignment is not None:
                self._alignment.add_imu(sample)
        elif self._t_imu is not None:
            dt = t - self._t_imu
            if dt > 0.0:
                nav.propagate(self._f_held, self._w_held, dt if dt < IMU_DT_MAX else IMU_DT_MAX)
        self._t_imu = t
        if good_a:
            self._f_held = accel
        if good_g:
            self._w_held = gyro
        if nav is not None and nav.x.item(STEPS) >= self._predict_steps:  # nav.steps, without the property
            self._predict_covariance()

    def _imu_garbage(self, t: float, good_a: bool, good_g: bool) -> None:
        """Flag a refused accelerometer or gyro sample (the last good one is held), or clear the flag."""
        for mon, good in ((self._mon_accel, good_a), (self._mon_gyro, good_g)):
            if good:
                mon.accepted(t)
            else:
                mon.refused_garbage(t)

    def _watch_stuck(self, accel: Vec3, gyro: Vec3) -> None:
        """Count bit-identical consecutive samples (real noise never repeats a float triple)."""
        if accel == self._last_accel:
            self._acc_repeats += 1
            self._mon_accel.stuck = self._acc_repeats >= self._stuck_repeats
        elif self._acc_repeats:
            self._acc_repeats = 0
            self._mon_accel.stuck = False
        if gyro == self._last_gyro:
            self._gyr_repeats += 1
            self._mon_gyro.stuck = self._gyr_repeats >= self._stuck_repeats
        elif self._gyr_repeats:
            self._gyr_repeats = 0
            self._mon_gyro.stuck = False
        self._last_accel, self._last_gyro = accel, gyro

    def _predict_covariance(self) -> None:
        nav, cov = self._nav, self._cov
        assert nav is not None and cov is not None
        if nav.steps == 0:
            return
        nav.steps = 0
        dv, T = nav.take_increment()
        cov.predict(dv, nav.rows(), T, self._q_unit * (T * T))
        self._history.record(self._now, nav.r, nav.v)

    # --- fusion -------------------------------------------------------------------------------
    def fuse_gps(self, sample: GpsSample) -> None:
        """Fuse one fix (position, velocity) against the state at the fix's time."""
        mon = self._monitors[SensorKind.GPS]
        now = self._advance(sample.t)
        mon.received(now)
        p, v = sample.position_g, sample.velocity_g
        if sample.fix_type >= 2 and not (
            _finite_norm_at_most(p, GPS_POS_ABSURD)
            and _finite_norm_at_most(v, GPS_VEL_ABSURD)
            and 0.0 <= sample.eph < 1e6
            and 0.0 <= sample.epv < 1e6
            and math.isfinite(sample.t)
        ):
            mon.refused_garbage(now)
            self._gps_quality = "invalid data"
            return
        self._gps_quality = self._gps_quality_failure(sample)
        if self._gps_quality is not None:
            return  # not used, not a rejection: the receiver says so itself
        if self._nav is None:
            if self._alignment is not None:
                self._alignment.add_gps(sample)
                self._try_align()
            mon.accepted(now)
            return
        self._fuse_fix(sample)

    def _advance(self, t: float) -> float:
        """The estimator's clock: the latest sample time seen (the IMU's, unless the IMU is silent)."""
        if t > self._now and t - self._now < CLOCK_JUMP_MAX:  # False for NaN; a wild t does not move the clock
            self._now = t
        return self._now

    def _gps_quality_failure(self, s: GpsSample) -> str | None:
        c = self.config
        if s.fix_type < 3:
            return "no 3D fix"
        if s.satellites < c.req_nsats:
            return f"{s.satellites} satellites (< {c.req_nsats})"
        if s.eph > c.req_eph:
            return f"horizontal accuracy {s.eph:.1f} m (> {c.req_eph:.1f} m)"
        if s.epv > c.req_epv:
            return f"vertical accuracy {s.epv:.1f} m (> {c.req_epv:.1f} m)"
        return None

    def _fuse_fix(self, s: GpsSample) -> None:
        nav, cov, c, mon, now = self._nav, self._cov, self.config, self._monitors[SensorKind.GPS], self._now
        assert nav is not None and cov is not None
        past = self._history.at(s.t) if s.t < now else (*nav.r, *nav.v)
        if past is None:
            return  # older than the history: stale, dropped (as EKF2 drops data behind its horizon)
        z = (*s.position_g, *s.velocity_g)
        y = [z[i] - past[i] for i in range(6)]
        var_h = max(s.eph, c.gps_pos_noise) ** 2
        var_v = max(s.epv, 1.5 * c.gps_pos_noise) ** 2
        var_vel = c.gps_vel_noise**2
        r_var = (var_h, var_h, var_v, var_vel, var_vel, var_vel)
        ratio = [y[i] * y[i] / (self._gate(i) ** 2 * cov.innovation_variance(i, r_var[i])) for i in range(6)]
        self._ratios["pos_h"] = max(ratio[0], ratio[1])
        self._ratios["pos_v"] = ratio[2]
        self._ratios["vel"] = max(ratio[3:6])
        ok_h = self._ratios["pos_h"] <= 1.0
        ok_v = ratio[2] <= 1.0
        ok_vel = self._ratios["vel"] <= 1.0
        self._gps_glitch = not (ok_h and ok_vel)
        lost = self._last_horiz_aid is None or now - self._last_horiz_aid > c.noaid_timeout
        if lost and not (ok_h and ok_vel):
            self._reset_to_fix(s, z, past, var_h, var_v, var_vel)
            mon.accepted(now)
            return
        index = [i for i, ok in ((0, ok_h), (1, ok_h), (2, ok_v), (3, ok_vel), (4, ok_vel), (5, ok_vel)) if ok]
        if not index:
            mon.rejected(now)
            return
        if self._fuse(index, dict(enumerate(y)), dict(enumerate(r_var))):
            mon.accepted(now)
            if ok_h or ok_vel:
                self._last_horiz_aid = now
            if ok_v or ok_vel:
                self._last_vert_aid = now
            if ok_v:
                self._last_gps_vert = now

    def _gate(self, i: int) -> float:
        return self.config.gps_pos_gate if i < 3 else self.config.gps_vel_gate

    def _reset_to_fix(
        self, s: GpsSample, z: tuple[float, ...], past: tuple[float, ...], var_h: float, var_v: float, var_vel: float
    ) -> None:
        """Put position and velocity on the fix (moved by the motion since its time); their covariance to the fix's."""
        nav, cov = self._nav, self._cov
        assert nav is not None and cov is not None
        dx = [0.0] * N_STATES
        for i in range(6):
            dx[i] = z[i] - past[i]
        nav.inject(dx, self.config.acc_bias_limit, self.config.gyr_bias_limit)
        self._history.corrected(dx)
        P = cov.P
        P[0:6, :] = 0.0
        P[:, 0:6] = 0.0
        P[np.arange(6), np.arange(6)] = (var_h, var_h, var_v, var_vel, var_vel, var_vel)
        self._last_horiz_aid = self._last_vert_aid = self._last_gps_vert = self._now
        self._gps_glitch = False
        self._cached = None

    def fuse_baro(self, sample: BaroSample) -> None:
        """Fuse the barometric height h_b - b (h_b = alt_amsl - home alt, b the learnt offset)."""
        mon, now, c = self._monitors[SensorKind.BARO], self._advance(sample.t), self.config
        mon.received(now)
        alt = sample.altitude_amsl_m
        if not -BARO_ALT_ABSURD <= alt <= BARO_ALT_ABSURD:
            mon.refused_garbage(now)
            return
        nav, cov = self._nav, self._cov
        if nav is None or cov is None:
            mon.accepted(now)
            return
        h = alt - (self._home_alt if self._home_alt is not None else 0.0)
        r_var = c.baro_noise**2
        bias = self._baro_bias
        if bias is None:
            self._baro_bias = HeightBias(h - nav.r[2], r_var + float(cov.P[2, 2]), c.baro_bias_walk)
            mon.accepted(now)
            return
        if self._last_gps_vert is not None and now - self._last_gps_vert <= GPS_VERT_AID_FOR_BIAS:
            bias.update(now, h - nav.r[2], r_var + float(cov.P[2, 2]))
        y = h - bias.bias - nav.r[2]
        var = r_var + bias.var
        ratio = y * y / (c.baro_gate**2 * cov.innovation_variance(POS + 2, var))
        self._ratios["pos_v"] = ratio  # the last height source's, as EKF2's hgt_test_ratio
        if ratio > 1.0:
            mon.rejected(now)
            return
        if self._fuse([POS + 2], {POS + 2: y}, {POS + 2: var}):
            mon.accepted(now)
            self._last_vert_aid = now

    def fuse_mag(self, sample: MagSample) -> None:
        """Fuse the magnetic heading (yaw only)."""
        mon, now, c = self._monitors[SensorKind.MAG], self._advance(sample.t), self.config
        mon.received(now)
        m = sample.field_f
        n2 = m[0] * m[0] + m[1] * m[1] + m[2] * m[2]
        if not MAG_MIN * MAG_MIN <= n2 <= MAG_MAX * MAG_MAX:
            mon.refused_garbage(now)
            return
        nav, cov = self._nav, self._cov
        if nav is None or cov is None:
            if self._alignment is not None:
                self._alignment.add_mag(sample)
                self._try_align()
            mon.accepted(now)
            return
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = nav.rows()
        mx = r00 * m[0] + r01 * m[1] + r02 * m[2]
        my = r10 * m[0] + r11 * m[1] + r12 * m[2]
        mz = r20 * m[0] + r21 * m[1] + r22 * m[2]
        h2 = mx * mx + my * my
        if h2 < MAG_HORIZ_MIN * MAG_HORIZ_MIN:
            mon.rejected(now)
            return
        y = _wrap(0.5 * math.pi - c.mag_declination - math.atan2(my, mx))
        # Yaw only, as EKF2's heading fusion. The heading also sees the tilt through the inclination
        # (d/d dtheta = (-m_x m_z / h^2, -m_y m_z / h^2, 1)); fused as a row, that made the magnetometer a tilt
        # sensor whose noise held a 0.035 rad roll error against the GPS in a hover. Counted as measurement
        # noise instead (the tilt's variance seen through it), the filter stays consistent and the tilt is the
        # accelerometer's and the GPS's alone.
        c0, c1 = -mx * mz / h2, -my * mz / h2
        P = cov.P
        tilt_var = c0 * c0 * P[ATT, ATT] + 2.0 * c0 * c1 * P[ATT, ATT + 1] + c1 * c1 * P[ATT + 1, ATT + 1]
        dx = np.zeros(N_STATES)
        ratio = cov.fuse_attitude_row((0.0, 0.0, 1.0), y, c.heading_noise**2 + float(tilt_var), c.heading_gate, dx)
        self._ratios["mag"] = ratio if math.isfinite(ratio) else 1e6
        if ratio > 1.0:
            mon.rejected(now)
            return
        if self._apply(True, dx, None):
            mon.accepted(now)

    def _fuse(self, index: list[int], y: dict[int, float], r_var: dict[int, float]) -> bool:
        """Fuse the components ``index`` in sequence and inject; False (and nothing changed) if a number turned non-finite."""
        nav, cov = self._nav, self._cov
        assert nav is not None and cov is not None
        backup = cov.P.copy() if len(index) > 1 else None
        dx = np.zeros(N_STATES)
        all_fused = True
        for i in index:
            all_fused = cov.fuse(i, y[i], r_var[i], dx) and all_fused
        return self._apply(all_fused, dx, backup)

    def _apply(self, fused: bool, dx: Array, backup: Array | None) -> bool:
        """Inject dx into the nominal state; or, when a number turned non-finite, put P back and change nothing.

        ``backup`` is P before a sequence of scalar updates (None for one: it changes P only when finite).
        """
        nav, cov = self._nav, self._cov
        assert nav is not None and cov is not None
        correction = dx.tolist()
        if not fused or not math.isfinite(sum(correction)):  # inf - inf and overflow end in nan or inf
            if backup is not None:
                cov.P = backup
            return False
        nav.inject(correction, self.config.acc_bias_limit, self.config.gyr_bias_limit)
        self._history.corrected(correction)
        self._cached = None
        return True

    # --- initialisation ------------------------------------------------------------------------
    def _try_align(self) -> None:
        a = self._alignment
        if a is None or not a.ready() or a.gps is None:
            return
        c = self.config
        sig = (c.init_pos_sigma, c.init_vel_sigma, c.init_tilt_sigma, c.init_yaw_sigma, c.init_acc_bias_sigma, c.init_gyr_bias_sigma)
        self._start(self._now, a.gps.position_g, a.gps.velocity_g, a.attitude(), sig)

    def _start(self, t: float, r: Vec3, v: Vec3, q: Quat, sig: tuple[float, float, float, float, float, float]) -> None:
        pos, vel, tilt, yaw, ab, gb = sig
        self._nav = Strapdown(r, v, q, self.config.gravity)
        self._cov = ErrorCovariance(np.array((pos, pos, pos, vel, vel, vel, tilt, tilt, yaw, ab, ab, ab, gb, gb, gb)))
        self._alignment = None
        self._now = t
        self._t_imu = t if self._t_imu is None else self._t_imu
        self._last_horiz_aid = self._last_vert_aid = t
        self._history.record(t, self._nav.r, self._nav.v)
        self._cached = None

    # --- health ------------------------------------------------------------------------------
    def status(self, t: float) -> EstimatorStatus:
        """The health at t (s): validity flags, test ratios, accuracies, per-sensor health and the pre-arm failures."""
        c, t = self.config, float(t)
        sensors = {kind: mon.health(t, c.sensor_timeout, c.reject_time) for kind, mon in self._monitors.items()}
        aligned = self._cov is not None
        P = self._cov.P if self._cov is not None else None
        h_acc = math.sqrt(float(max(P[0, 0], P[1, 1]))) if P is not None else math.inf
        v_acc = math.sqrt(float(P[2, 2])) if P is not None else math.inf
        horiz_aided = aligned and self._last_horiz_aid is not None and t - self._last_horiz_aid <= c.noaid_timeout
        vert_aided = aligned and self._last_vert_aid is not None and t - self._last_vert_aid <= c.noaid_timeout
        attitude_valid = aligned and sensors[SensorKind.GYRO].healthy and sensors[SensorKind.ACCEL].healthy
        status = EstimatorStatus(
            t=t,
            attitude_valid=attitude_valid,
            velocity_horiz_valid=horiz_aided,
            velocity_vert_valid=vert_aided,
            position_horiz_valid=horiz_aided and h_acc <= c.eph_max,
            position_vert_valid=vert_aided,
            gps_glitch=self._gps_glitch,
            accel_error=self._mon_accel.garbage or self._mon_accel.stuck,
            velocity_test_ratio=self._ratios["vel"],
            position_horiz_test_ratio=self._ratios["pos_h"],
            position_vert_test_ratio=self._ratios["pos_v"],
            mag_test_ratio=self._ratios["mag"],
            position_horiz_accuracy=h_acc if math.isfinite(h_acc) else 1e6,
            position_vert_accuracy=v_acc if math.isfinite(v_acc) else 1e6,
            sensors=sensors,
            failed_checks=(),
        )
        failed = preflight_failures(status, aligned, self._gps_quality)
        return replace(status, failed_checks=failed) if failed else status

    def rejections(self, kind: SensorKind) -> tuple[int, int]:
        """(garbage samples refused, samples rejected in all) of one sensor since the start."""
        mon = self._monitors[kind]
        return mon.garbage_count, mon.rejected_count
