"""The arm's named poses: the start pose x_e(0) and the stowed pose, with the joint angles that realise them.

End-effector poses x_e are in the fuselage frame {f} (FLU): position (m) and RPY of fR_e
(rad, Section II); joint angles q_m (rad) in the URDF's order a1..a6. Numbers only (no
Pinocchio), so the scenarios and the CLI read the start pose without loading the model.

- :data:`X_E_INITIAL` -- x_e(0), where the arm is when a flight starts in the air and where
  the paper's scenarios start; :data:`NOMINAL_ARM_Q` realises it.
- :data:`X_E_STOWED` -- the arm folded for the ground; :data:`STOWED_ARM_Q` is its IK seed.
"""

from __future__ import annotations

import numpy as np

# Start joint angles (rad) that realise X_E_INITIAL with the shipped mount (tools/make_urdf.py);
# the IK branch from which the scenarios' paths stay inside the joint limits and away from
# singular poses (a4 = 0).
NOMINAL_ARM_Q = np.deg2rad([-77.6, -90.1, 76.7, 98.8, 4.3, -2.6])
X_E_INITIAL = np.array([0.3, 0.0, -0.75, 0.0, 0.0, 0.0])

# Stowed arm for the ground (firmware_sim/core/ground.py): the upper arm folded forward level with
# the shoulder, the forearm up, the probe tucked ahead of the fuselage at its belly. Nothing is
# lower than the shoulder (a2 at z = -0.379 m in {f}, fixed by the mount), so the gear can stay
# short; on the IK branch of NOMINAL_ARM_Q: the straight line in x_e from X_E_STOWED to
# X_E_INITIAL keeps every joint >= 11 deg inside its limits and sigma_min(J_eq) >= 0.16, and
# its IK continuation ends at NOMINAL_ARM_Q (tests/unit/test_ground.py). Joint margins 12, 11,
# 12, 57, 170, 66 deg; sigma_min(J_eq) = 0.168. STOWED_ARM_Q is the IK seed for X_E_STOWED.
STOWED_ARM_Q = np.deg2rad([-157.8, -108.8, 158.0, 63.0, 0.4, -53.7])
X_E_STOWED = np.array([0.47, -0.155, -0.03, 1.05, -0.3, -0.85])
