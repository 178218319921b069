"""Set-point limits both sides apply: the vehicle refuses a set-point beyond them, the ground client
refuses to send one (its mission files, ``goto`` and ``ee``).

UAV set-points, in {g} relative to home (ENU, m):

- :data:`MAX_HORIZONTAL_M` -- largest horizontal distance from home;
- :data:`MIN_UP_M`, :data:`MAX_UP_M` -- the altitude band above home the vehicle accepts. The
  ground client keeps its set-points above the ground, in (0, :data:`MAX_UP_M`] (home is on it).

End-effector set-points x_e^des, in the fuselage frame {f} (FLU; RPY of fR_e, Section II):

- :data:`EE_MAX_OFFSET_M` -- largest |x|, |y|, |z| (m): out of any reach of the arm beyond it
  (links 1.18 m plus the mount); reachability itself is the vehicle's inverse kinematics' to judge;
- :data:`EE_MAX_PITCH_DEG` / :data:`EE_MAX_PITCH` (deg / rad) -- largest |pitch|: beyond it the RPY
  rate map T of eq. (8) is too close to singular;
- :data:`EE_MAX_ROLL_YAW_DEG` / :data:`EE_MAX_ROLL_YAW` (deg / rad) -- largest |roll| and |yaw|, the
  range of MAV_CMD_UAVM_EE_SETPOINT in the dialect (a larger angle is a unit mistake).

The radian values are what the vehicle compares with (``math.radians`` of the degrees: the
ground client rounds to float32 within exactly these).
"""

from __future__ import annotations

import math
from typing import Final

MAX_HORIZONTAL_M: Final = 1000.0
MIN_UP_M: Final = -100.0
MAX_UP_M: Final = 500.0

EE_MAX_OFFSET_M: Final = 2.0
EE_MAX_PITCH_DEG: Final = 80.0
EE_MAX_PITCH: Final = math.radians(EE_MAX_PITCH_DEG)
EE_MAX_ROLL_YAW_DEG: Final = 180.0
EE_MAX_ROLL_YAW: Final = math.radians(EE_MAX_ROLL_YAW_DEG)  # == math.pi
