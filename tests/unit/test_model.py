from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from firmware_sim.core.arm_poses import X_E_INITIAL
from firmware_sim.core.model import UavmModel, configuration, load_model, solve_arm_ik
from uavm_sitl.contracts.errors import ModelError


def test_fuselage_is_the_papers_uav(uavm: UavmModel) -> None:
    import xml.etree.ElementTree as ET

    link = ET.parse(uavm.urdf_path).getroot().find("link[@name='fuselage']/inertial")
    assert float(link.find("mass").get("value")) == pytest.approx(37.6)
    inertia = link.find("inertia")
    assert [float(inertia.get(k)) for k in ("ixx", "iyy", "izz")] == [1.46, 0.36, 1.46]
    assert link.find("origin").get("xyz").split() == ["0", "0", "0.0"]  # {f} is the UAV's CoM
    assert uavm.model.joints[1].shortname() == "JointModelFreeFlyer"
    assert uavm.nq == 13 and uavm.nv == 12


def test_arm_is_a_realistic_lwr(uavm: UavmModel) -> None:
    arm_mass = uavm.total_mass - 37.6
    assert 12.0 < arm_mass < 16.0  # the LWR 4 weighs about 14 kg
    assert np.allclose(np.degrees(uavm.arm_upper), [170, 120, 170, 120, 170, 120])
    assert np.allclose(uavm.arm_lower, -uavm.arm_upper)


def test_start_pose_is_reachable_and_well_conditioned(uavm: UavmModel, q_m0: np.ndarray) -> None:
    assert np.all(q_m0 > uavm.arm_lower) and np.all(q_m0 < uavm.arm_upper)
    data = uavm.create_data()
    J = pin.computeFrameJacobian(uavm.model, data, configuration(np.zeros(3), np.zeros(3), q_m0), uavm.ee_frame_id, pin.LOCAL)
    assert np.linalg.svd(J[:, 6:], compute_uv=False)[-1] > 0.1


def test_unreachable_pose_is_a_clear_error(uavm: UavmModel) -> None:
    with pytest.raises(ModelError, match="not reachable|beyond their limits"):
        solve_arm_ik(uavm, np.array((3.0, 0.0, -0.75, 0.0, 0.0, 0.0)))
    assert np.allclose(solve_arm_ik(uavm, X_E_INITIAL), solve_arm_ik(uavm, X_E_INITIAL))


def test_missing_urdf_is_a_model_error(tmp_path) -> None:
    with pytest.raises(ModelError, match="not found"):
        load_model(tmp_path / "none.urdf")


def test_shipped_urdf_is_what_the_generator_writes(uavm: UavmModel) -> None:
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).resolve().parents[2] / "tools" / "make_urdf.py"
    generated = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, check=True).stdout
    assert generated == uavm.urdf_path.read_text()
