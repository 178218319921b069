"""The live view's pure parts and its one-line errors, in-process (no vehicle, no browser).

- :mod:`gcs.view.columns` decodes a payload into the same numbers as the schema's own decoder,
  counts lost records and a restart;
- :mod:`gcs.view.mavlink_pose` turns MAVLink's NED/FRD into the scene's ENU/FLU pose;
- ``uavm-gcs view``: a ``--web`` port in use and a missing Rerun SDK are one line and exit 2.
"""

from __future__ import annotations

import socket
import sys
from types import SimpleNamespace

import numpy as np
import pytest

from gcs.cli import main
from gcs.view.columns import KeyCounter, records, series_columns
from gcs.view.mavlink_pose import MavlinkPose
from uavm_sitl.contracts.errors import ProtocolError
from uavm_sitl.contracts.protocol.frames import ned_frd_from_enu_flu, quaternion_from_matrix
from uavm_sitl.contracts.protocol.zenoh_schema import Kind, decode, encode
from uavm_sitl.contracts.rotations import matrix_from_rpy


def _state(step: int, sensed: bool) -> tuple[float, ...]:
    truth = (0.1 * step, 0.2, 1.5, 0.0, 0.0, 0.38268343236508984, 0.9238795325119, 0.1, 0.0, 0.0, 0.0, 0.0, 0.3,
             0.1, 0.2, 0.3, 0.4, 0.5, 0.6)  # fmt: skip
    estimate = tuple(v + (0.01 if sensed and i < 3 else 0.0) for i, v in enumerate(truth))
    return (step, step * 0.001, *truth, *estimate)


def test_a_state_payload_decodes_to_the_schemas_numbers_in_columns() -> None:
    payload = encode(Kind.STATE, 7, [_state(k, sensed=True) for k in range(50)])
    seq0, rows = records(payload, Kind.STATE)
    samples = decode(payload, Kind.STATE)
    assert seq0 == 7 and len(rows) == 50
    assert np.array_equal(rows["truth"]["r_f"], [s.truth.r_f for s in samples])
    assert np.array_equal(rows["truth"]["quat_xyzw"], [s.truth.quaternion for s in samples])
    assert np.array_equal(rows["estimate"]["q_m"], [s.estimate.q_m for s in samples])
    t, columns = series_columns(Kind.STATE, rows, uav_setpoint_g=(0.0, 0.2, 1.5))
    assert np.array_equal(t, [s.t for s in samples])
    assert np.allclose(columns["uav_error/x"], [s.truth.r_f[0] for s in samples])
    assert np.allclose(columns["estimate/error"], 0.01 * np.sqrt(3))
    with pytest.raises(ProtocolError, match="payload kind passivity received on a state key"):
        records(encode(Kind.PASSIVITY, 0, [(0, 0.0, *[0.0] * 8, False, True)]), Kind.STATE)


def test_ideal_sensing_plots_no_estimate_and_the_pc_flags_are_numbers() -> None:
    _, rows = records(encode(Kind.STATE, 0, [_state(k, sensed=False) for k in range(3)]), Kind.STATE)
    assert series_columns(Kind.STATE, rows, None)[1] == {}
    _, rows = records(encode(Kind.PASSIVITY, 0, [(k, k * 0.001, *[1.0] * 8, k == 1, False) for k in range(3)]),
                      Kind.PASSIVITY)  # fmt: skip
    _, columns = series_columns(Kind.PASSIVITY, rows, None)
    assert columns["pc/z_active"].tolist() == [0.0, 1.0, 0.0] and columns["energy/E_obs_z"].tolist() == [1.0] * 3


def test_the_counter_counts_records_lost_between_puts_and_a_restart() -> None:
    counter = KeyCounter()
    assert counter.add(100, 50)  # joined late: not lost
    assert counter.add(150, 50)
    assert counter.add(230, 10)  # 30 missing
    assert (counter.first_seq, counter.received, counter.lost) == (100, 110, 30)
    assert not counter.add(0, 50)  # seq went back: the vehicle restarted


def _msg(kind: str, src: int = 1, **fields: object) -> SimpleNamespace:
    return SimpleNamespace(get_type=lambda: kind, get_srcSystem=lambda: src, **fields)


def test_the_mavlink_pose_is_the_scenes_enu_flu() -> None:
    pose = MavlinkPose()
    assert not pose.feed(_msg("LOCAL_POSITION_NED", time_boot_ms=10, x=1.0, y=2.0, z=-3.0))  # before a heartbeat
    assert not pose.feed(_msg("HEARTBEAT", src=245, type=6))  # a ground station
    assert pose.feed(_msg("HEARTBEAT", type=4))
    r_enu_flu = matrix_from_rpy(np.array((0.1, -0.2, 0.7)))
    w, x, y, z = quaternion_from_matrix(ned_frd_from_enu_flu(r_enu_flu))
    pose.feed(_msg("ATTITUDE_QUATERNION", time_boot_ms=20, q1=w, q2=x, q3=y, q4=z))
    pose.feed(_msg("LOCAL_POSITION_NED", time_boot_ms=30, x=1.0, y=2.0, z=-3.0))
    assert not pose.complete()
    pose.feed(_msg("UAVM_ARM_JOINT_STATE", time_boot_ms=40, position=[0.1, 0.2, 0.3, 0.4, 0.5, 0.6]))
    pose.feed(_msg("UAVM_EE_STATE", time_boot_ms=50, force_x=-20.0, force_y=0.0, force_z=0.0))
    assert pose.complete() and pose.t == 0.05
    assert pose.r_f == (2.0, 1.0, 3.0)
    assert np.allclose(pose.quat_wxyz, quaternion_from_matrix(r_enu_flu))
    assert pose.contact_force_g == (0.0, -20.0, -0.0)
    assert [name for _, row in pose.take_rows() for name in row][:2] == ["contact/fx", "contact/fy"]
    pose.feed(_msg("ATTITUDE", time_boot_ms=5000))
    pose.feed(_msg("ATTITUDE", time_boot_ms=20))  # time went back by more than a second: a restart
    assert pose.boot == 1 and not pose.complete()


def test_a_web_port_in_use_is_one_line_and_exit_2(capsys) -> None:
    with socket.socket() as taken:
        taken.bind(("0.0.0.0", 0))
        taken.listen()
        port = taken.getsockname()[1]
        assert main(["view", "--web", str(port)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"uavm-gcs: error: --web {port}: the port is in use")


def test_without_rerun_the_view_says_in_one_line_what_to_install(monkeypatch, capsys) -> None:
    monkeypatch.setitem(sys.modules, "rerun", None)  # as without the view extra
    assert main(["view", "--web", "0"]) == 2
    assert capsys.readouterr().err == "uavm-gcs: error: the 3D view needs the Rerun SDK: pip install 'uavm-sitl[view]'\n"


@pytest.mark.parametrize(("argv", "message"), [
    (["--rate", "100"], "--rate must be 1..60 Hz"),
    (["--screenshot", "x.png"], "--screenshot of a live vehicle needs --duration S"),
    (["missing.rrd"], "missing.rrd: No such file or directory"),
])  # fmt: skip
def test_bad_options_are_one_line_before_anything_starts(argv: list[str], message: str, capsys) -> None:
    assert main(["view", *argv]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err
