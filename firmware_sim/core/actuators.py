"""The actuators between the controllers and the plant: delay, rotor lag, saturation. No I/O, no clock.

The paper assumes ideal actuators (tau_b of eq. 2 is what the controllers command). With
``SIM_SENSED = 1`` (the sensed chain) the commands pass through this model on their way
to the dynamics; with ``SIM_SENSED = 0`` the vehicle bypasses it entirely (the paper's
assumption: the plant gets the commands exactly, bit for bit and at no cost).

Per step of dT, in this order (a command is the rotor's (f_th, tau_uav) in {f} and the
arm's joint torques tau_m, after the passivity controller):

1. **Delay** (``SIM_CTRL_DELAY``, whole steps N): the command computed in step k acts in
   step k + N (the bus, the servo's PWM frame). Before the first command the line is full
   of copies of it: the vehicle starts with its actuators in steady state.
2. **Saturation**: thrust in [``SIM_THRUST_MIN``, ``SIM_THRUST_MAX``] (N; the lower bound
   only while armed: a disarmed rotor gives none), body torque within +-``SIM_TORQUE_RP``
   (roll, pitch) and +-``SIM_TORQUE_YAW`` (N*m), joint torques within the KUKA LWR 4's
   data-sheet limits (:data:`JOINT_TORQUE_MAX`).
3. **Rotor lag** (``SIM_ROTOR_TC``, s): thrust and body torque follow the saturated
   command as a first-order lag, y+ = y + (1 - exp(-dT/tc)) (u - y), the exact step
   response of a zero-order-held input (0: none). The arm's joint torques have no lag:
   the LWR's joint torque loop runs at 3 kHz, faster than dT.

Disarming stops the rotor at once (the kill): thrust and torque 0, the rotor's lag state
and its queued commands cleared; arming spins it up through the delay and the lag.

What the passivity observer sees through this model is decided in
:mod:`firmware_sim.core.vehicle` (it observes the power the applied effort exchanges,
which the onboard controller knows because it knows its own actuators:
:meth:`Actuators.preview_rotor`).

Sources of the defaults (uavm_sitl/contracts/params.py): the joint limits are the LWR 4
data sheet's; the rotor's are estimates for a helicopter-type UAV of the paper's class
(DLR's SUPER-Helicopter airframe, the SwissDrones SDO 50 V2, lifts a payload of up to
45 kg besides itself), scaled to the model's mass (51.4 kg, 504 N of weight).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from firmware_sim.core.jit import float_array, kernel

Array = NDArray[np.float64]

Rotor = tuple[float, float, float, float]  # (f_th N, tau_uav x, y, z N*m), body frame {f}

#: KUKA LWR 4 data sheet: maximum joint torque (N*m) of axes A1..A7.
LWR4_JOINT_TORQUE_MAX: Mapping[str, float] = {
    "A1": 176.0, "A2": 176.0, "A3": 100.0, "A4": 100.0, "A5": 100.0, "A6": 38.0, "A7": 38.0,
}  # fmt: skip
#: The model's joints a1..a6 are the LWR's axes A1..A6 in order (same axes, same +-170/120 deg
#: limits); A7 is fixed (Assumption 1), so its 38 N*m has no joint here.
MODEL_JOINT_AXES: tuple[str, ...] = ("A1", "A2", "A3", "A4", "A5", "A6")
#: N*m, the torque limit of each of the model's joints a1..a6 (the URDF's effort limits agree).
JOINT_TORQUE_MAX: tuple[float, ...] = tuple(LWR4_JOINT_TORQUE_MAX[axis] for axis in MODEL_JOINT_AXES)


@dataclass(frozen=True)
class ActuatorParams:
    """Delay (steps), rotor lag (s) and the limits (N, N*m) of :class:`Actuators`."""

    delay_steps: int
    rotor_time_constant: float  # s
    thrust_min: float  # N, while armed
    thrust_max: float  # N
    torque_max: tuple[float, float, float]  # N*m, per body axis
    joint_torque_max: tuple[float, ...] = JOINT_TORQUE_MAX  # N*m, a1..a6

    @classmethod
    def from_params(cls, p: Mapping[str, float]) -> ActuatorParams:
        rp, yaw = float(p["SIM_TORQUE_RP"]), float(p["SIM_TORQUE_YAW"])
        return cls(
            delay_steps=int(p["SIM_CTRL_DELAY"]),
            rotor_time_constant=float(p["SIM_ROTOR_TC"]),
            thrust_min=float(p["SIM_THRUST_MIN"]),
            thrust_max=float(p["SIM_THRUST_MAX"]),
            torque_max=(rp, rp, yaw),
        )


# Layout of the packed parameters (Actuators.params_array) the kernels read.
DELAY, LAG_GAIN, THRUST_MIN, THRUST_MAX, TORQUE_MAX, JOINT_MAX = 0, 1, 2, 3, 4, 7
# Layout of the packed state (Actuators.state): primed (0/1), the rotor's lag state y (4), the delay line's head.
PRIMED, ROTOR, HEAD = 0, 1, 5
STATE_SIZE = 6


class Actuators:
    """The command path's state: the delay line and the rotor's lag state, in arrays the compiled step shares.

    ``state`` (:data:`STATE_SIZE`) and ``line`` (one row per queued step: rotor (4), joint torques)
    are advanced by :func:`actuators_apply`, from this class or inside
    :func:`firmware_sim.core.step_kernel.sensed_step`; ``params_array`` is :class:`ActuatorParams` packed.
    """

    def __init__(self, params: ActuatorParams, dt: float) -> None:
        if params.thrust_min > params.thrust_max:
            raise ValueError(f"thrust limits [{params.thrust_min}, {params.thrust_max}] N are empty")
        self.params = params
        tc = params.rotor_time_constant
        self.lag_gain = 1.0 if tc <= 0.0 else -math.expm1(-dt / tc)  # 1 - exp(-dT/tc)
        joints = len(params.joint_torque_max)
        self.params_array = np.array(
            (params.delay_steps, self.lag_gain, params.thrust_min, params.thrust_max, *params.torque_max,
             *params.joint_torque_max), dtype=float,
        )  # fmt: skip
        self.state = np.zeros(STATE_SIZE)
        self.line = np.zeros((max(params.delay_steps, 1), 4 + joints))  # a ring of delay_steps rows (none used at 0)
        self._out = np.empty(4 + joints)

    def preview_rotor(self, rotor: Rotor) -> Rotor:
        """What the rotor would apply in this step if this step's command were ``rotor`` (no state change).

        With a delay it does not depend on ``rotor`` at all: the command acting now was sent N steps ago.
        """
        out = self._out
        actuators_preview(self.params_array, self.state, self.line, float_array(rotor), out)
        f, t0, t1, t2 = out[:4].tolist()
        return (f, t0, t1, t2)

    def apply(self, rotor: Rotor, joints: Sequence[float], armed: bool) -> tuple[Rotor, list[float]]:
        """Send this step's command; returns (rotor, joint torques a1..a6) acting on the plant during this step."""
        out = self._out
        actuators_apply(self.params_array, self.state, self.line, float_array(rotor), float_array(joints), armed, out)
        f, t0, t1, t2 = out[:4].tolist()
        return (f, t0, t1, t2), out[4:].tolist()


@kernel
def _saturated(params: Array, u: Array, out: Array) -> None:
    """Step 2 of the module docstring: the rotor command ``u`` (4) within its limits, into ``out`` (4)."""
    f = u[0]
    lo, hi = params[THRUST_MIN], params[THRUST_MAX]
    out[0] = lo if f < lo else (hi if f > hi else f)
    for i in range(3):
        t, m = u[1 + i], params[TORQUE_MAX + i]
        out[1 + i] = -m if t < -m else (m if t > m else t)


@kernel
def _output(params: Array, state: Array, u: Array, out: Array) -> None:
    """The rotor's output this step for the command ``u``: saturated, then lagged, y + (1 - exp(-dT/tc)) (u - y)."""
    _saturated(params, u, out)
    a = params[LAG_GAIN]
    if a != 1.0:
        for i in range(4):
            y = state[ROTOR + i]
            out[i] = y + a * (out[i] - y)


@kernel
def actuators_preview(params: Array, state: Array, line: Array, rotor: Array, out: Array) -> None:
    """:meth:`Actuators.preview_rotor` on the packed arrays: the rotor's output (4) into ``out``, no state change."""
    if state[PRIMED] == 0.0:
        _saturated(params, rotor, out)
    elif params[DELAY] > 0.0:
        _output(params, state, line[int(state[HEAD]), 0:4], out)  # the command sent N steps ago acts now
    else:
        _output(params, state, rotor, out)


@kernel
def actuators_apply(
    params: Array, state: Array, line: Array, rotor: Array, joints: Array, armed: bool, out: Array
) -> None:
    """Send this step's command (rotor (4), joint torques): what acts during this step into ``out`` (4 + joints).

    Steps 1-3 of the module docstring, and the kill while disarmed; advances ``state`` and ``line``.
    """
    n, width = int(params[DELAY]), line.shape[1]
    if state[PRIMED] == 0.0:  # steady state at the first command: the line full of it, the rotor applying it
        for k in range(n):
            for i in range(4):
                line[k, i] = rotor[i] if armed else 0.0
            line[k, 4:] = joints
        if armed:
            _saturated(params, rotor, state[ROTOR : ROTOR + 4])
        state[PRIMED] = 1.0
    acting = np.empty(width)
    for i in range(4):
        acting[i] = rotor[i] if armed else 0.0
    acting[4:] = joints
    if not armed:  # the kill: the rotor and its queued commands stop
        state[ROTOR : ROTOR + 4] = 0.0
        for k in range(n):
            line[k, 0:4] = 0.0
    if n > 0:  # append this step's command, take the one sent N steps ago
        head = int(state[HEAD])
        queued = line[head].copy()
        line[head] = acting
        acting = queued
        state[HEAD] = (head + 1) % n
    if armed:
        _output(params, state, acting[0:4], out[0:4])
        state[ROTOR : ROTOR + 4] = out[0:4]
    else:
        out[0:4] = 0.0
    for i in range(width - 4):  # the joints' limits
        t, m = acting[4 + i], params[JOINT_MAX + i]
        out[4 + i] = -m if t < -m else (m if t > m else t)
