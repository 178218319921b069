"""The 3D view: the robot description's kinematics, the .rrd files read back with Rerun's own reader,
the MCAP's Foxglove 3D topics validated against Foxglove's JSON schemas, partial recordings, no Rerun.

In-process and short: a 3 s wall flight (contact from about 1 s) and synthetic recordings.
"""

from __future__ import annotations

import json
import subprocess
import sys
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from gcs.recording import RecordingWriter
from gcs.view.foxglove import SCENE_TOPIC, TF_PERIOD_NS, TF_TOPIC, foxglove_schema
from gcs.view.robot import Robot, matrices_of, quaternion_xyzw
from uavm_sitl.contracts.protocol.zenoh_schema import KinematicState, PassivitySample, StateSample, WrenchSample

ROOT = Path(__file__).resolve().parents[2]
rerun = pytest.importorskip("rerun", reason="the view extra (rerun-sdk) is not installed")


def test_the_ground_kinematics_of_the_urdf_are_pinocchios(uavm) -> None:
    import pinocchio as pin

    from firmware_sim.core.model import configuration

    robot = Robot.load()
    rng = np.random.default_rng(7)
    data = uavm.create_data()
    for _ in range(5):
        r_f, rpy, q_m = rng.normal(size=3), rng.uniform(-1, 1, 3), rng.uniform(-1, 1, 6)
        q = configuration(r_f, rpy, q_m)
        pin.framesForwardKinematics(uavm.model, data, q)
        tool = robot.tool_in_world(r_f, q[3:7], q_m)[0]
        assert np.allclose(tool, data.oMf[uavm.ee_frame_id].translation, atol=1e-12)
    rotations = matrices_of(rng.normal(size=(50, 4)))
    assert np.allclose(matrices_of(quaternion_xyzw(rotations)), rotations, atol=1e-12)
    assert {v.link for v in robot.visuals} == set(robot.links)  # every link is drawn
    assert robot.path == uavm.urdf_path  # one file for both sides


def test_the_visual_geometry_changes_nothing_pinocchio_builds(uavm, tmp_path: Path) -> None:
    import re

    import pinocchio as pin

    bare = tmp_path / "bare.urdf"
    bare.write_text(re.sub(r"\s*<visual>.*?</visual>", "", uavm.urdf_path.read_text()))
    assert "<visual>" in uavm.urdf_path.read_text() and "<visual>" not in bare.read_text()
    drawn = uavm.model
    plain = pin.buildModelFromUrdf(str(bare), pin.JointModelFreeFlyer())
    assert [f.name for f in plain.frames] == [f.name for f in drawn.frames]
    for a, b in zip(plain.frames, drawn.frames, strict=True):
        assert np.array_equal(a.placement.homogeneous, b.placement.homogeneous)
    for a, b in zip(plain.inertias, drawn.inertias, strict=True):
        assert np.array_equal(a.toDynamicParameters(), b.toDynamicParameters())
    for a, b in zip(plain.jointPlacements, drawn.jointPlacements, strict=True):
        assert np.array_equal(a.homogeneous, b.homogeneous)


def _chunks(path: Path) -> tuple[dict[str, int], dict[str, list[str]], dict[str, list[Any]]]:
    """Rows per entity (temporal), its timelines, and its sim_time values, as Rerun's reader sees the file."""
    from rerun.chunk import RrdReader

    rows: dict[str, int] = defaultdict(int)
    timelines: dict[str, list[str]] = {}
    times: dict[str, list[Any]] = defaultdict(list)
    for chunk in RrdReader(path).stream():
        timelines[chunk.entity_path] = chunk.timeline_names
        rows[chunk.entity_path] += chunk.num_rows
        if "sim_time" in chunk.timeline_names:
            times[chunk.entity_path] += chunk.to_record_batch().column("sim_time").to_pylist()
    return rows, timelines, times


@pytest.fixture(scope="module")
def wall_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, np.ndarray]]:
    from uavm_sitl.orchestration.report.rrd import write_rrd
    from uavm_sitl.orchestration.scenarios import get_scenario
    from uavm_sitl.orchestration.simulate import run_scenario

    result = run_scenario(get_scenario("wall"), duration_s=3.0)
    path = write_rrd(tmp_path_factory.mktemp("rrd") / "wall.rrd", get_scenario("wall"), result.series, 0.4)
    return path, result.series


def test_the_rrd_of_a_wall_flight_has_the_scene_and_the_plots_on_simulation_time(wall_run) -> None:
    from gcs.view.scene import pose_rows

    path, series = wall_run
    rows, timelines, times = _chunks(path)
    poses = pose_rows(series["t_s"])
    assert poses.size == 151  # 3 s at 50 Hz, and the last row
    for frame in ("fuselage", "link_1", "link_2", "link_3", "link_4", "link_5", "link_6"):
        assert rows[f"/transforms/{frame}"] == poses.size  # one frame of transforms per drawn pose
        assert np.allclose(np.array(times[f"/transforms/{frame}"], dtype="timedelta64[ns]").astype(float) * 1e-9,
                           series["t_s"][poses])
    for static in ("/uavm/fuselage/visual_0", "/uavm/tool/visual_1", "/transforms/tool", "/world/wall"):
        assert timelines[static] == []  # static
    assert "/world/ground" not in rows  # the in-process scenario flies in free space
    for entity in ("/world/contact_force", "/world/ee_setpoint", "/world/uav_setpoint", "/transforms/ee_setpoint"):
        assert entity in rows
    n = series["t_s"].size
    for name in ("energy/E_obs_z", "energy/E_obs_w", "energy/-E_z0", "pc/z_active", "contact/norm",
                 "port/energy_since_step", "port/stored_at_step", "uav_error/norm"):
        assert rows[f"/plots/{name}"] == n and timelines[f"/plots/{name}"] == ["sim_time"]  # the series whole
    assert max(np.linalg.norm(np.column_stack([series[f"force_{a}_N"] for a in "xyz"]), axis=1)) > 1.0  # it touched


def test_the_rrd_opens_with_the_rerun_cli(wall_run) -> None:
    cli = Path(sys.executable).with_name("rerun")
    if not cli.exists():
        pytest.skip("no rerun CLI beside the interpreter")
    verified = subprocess.run([str(cli), "rrd", "verify", str(wall_run[0])], capture_output=True, text=True, timeout=120)
    assert verified.returncode == 0, verified.stderr


def _state(k: int, x: float = 0.0) -> StateSample:
    truth = KinematicState((x, 0.0, 2.0), (0.0, 0.0, 0.0, 1.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0),
                           (0.1, 0.5, 0.0, -1.0, 0.0, 0.5))
    return StateSample(k, k, k * 0.001, truth, truth)


def _write_recording(path: Path, steps: int, zenoh: bool = True, close: bool = True) -> RecordingWriter:
    writer = RecordingWriter(path, path.with_suffix(".tlog"), {"connect": "test"})
    for k in range(steps):
        if not zenoh:
            break
        t_ns = k * 1_000_000
        writer.zenoh(_state(k, 0.001 * k), 1, t_ns, t_ns)
        force = (-5.0, 0.0, 0.0) if k > steps // 2 else (0.0, 0.0, 0.0)
        writer.zenoh(WrenchSample(k, k, k * 0.001, force, (0.0, 0.0, 0.0)), 1, t_ns, t_ns)
        writer.zenoh(PassivitySample(k, k, k * 0.001, -0.1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, False, False), 1, t_ns, t_ns)
    if close:
        writer.close({})
    else:
        writer.flush()
    return writer


def test_the_mcap_carries_the_robot_in_foxgloves_schemas(tmp_path: Path) -> None:
    import jsonschema
    from mcap.reader import make_reader

    path = tmp_path / "r.mcap"
    _write_recording(path, 2000)
    found: dict[str, list[dict[str, Any]]] = defaultdict(list)
    with open(path, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages(topics=[TF_TOPIC, SCENE_TOPIC]):
            assert schema.encoding == "jsonschema" and channel.message_encoding == "json"
            assert schema.name == {TF_TOPIC: "foxglove.FrameTransforms", SCENE_TOPIC: "foxglove.SceneUpdate"}[channel.topic]
            assert json.loads(schema.data) == foxglove_schema(schema.name.removeprefix("foxglove."))
            found[channel.topic].append(json.loads(message.data))
    assert len(found[TF_TOPIC]) == 2000 * 1_000_000 // TF_PERIOD_NS  # 2 s of state at 50 Hz
    assert len(found[SCENE_TOPIC]) == 2  # the first /tf, then every second
    for doc in found[TF_TOPIC][:5]:
        jsonschema.validate(doc, foxglove_schema("FrameTransforms"))
    jsonschema.validate(found[SCENE_TOPIC][0], foxglove_schema("SceneUpdate"))
    frames = {(t["parent_frame_id"], t["child_frame_id"]) for t in found[TF_TOPIC][0]["transforms"]}
    assert ("world", "fuselage") in frames and ("link_7", "tool") in frames and len(frames) == 10
    entities = found[SCENE_TOPIC][0]["entities"]
    assert {e["frame_id"] for e in entities} == set(Robot.load().links)
    assert sum(len(e["cubes"]) + len(e["cylinders"]) + len(e["spheres"]) for e in entities) == len(Robot.load().visuals)


def test_the_shipped_foxglove_schemas_are_what_foxglove_sdk_defines() -> None:
    pytest.importorskip("foxglove", reason="foxglove-sdk (the view extra) is not installed")
    pytest.importorskip("google.protobuf")
    sys.path.insert(0, str(ROOT / "tools"))
    try:
        import make_foxglove_schemas
    finally:
        sys.path.pop(0)
    for name in make_foxglove_schemas.MESSAGES:
        assert (ROOT / "gcs" / "schemas" / f"foxglove.{name}.json").read_text() == make_foxglove_schemas.text(name)


def test_a_recording_becomes_an_rrd_and_a_cut_one_a_partial_view(tmp_path: Path) -> None:
    from gcs.view.replay import recording_rrd

    full = tmp_path / "full.mcap"
    _write_recording(full, 1000)
    done = recording_rrd(full, tmp_path / "full.rrd")
    assert done.poses == 51 and "energy/E_obs_z" in done.series and "contact/norm" in done.series
    assert not any("Zenoh" in line or "cut short" in line for line in done.missing)
    rows, _, _ = _chunks(tmp_path / "full.rrd")
    assert rows["/transforms/fuselage"] == 51 and rows["/plots/energy/E_obs_z"] == 1000 and "/world/wall" in rows

    cut = tmp_path / "cut.mcap"
    data = full.read_bytes()
    cut.write_bytes(data[: len(data) * 2 // 3])  # as after kill -9
    done = recording_rrd(cut, tmp_path / "cut.rrd")
    assert any("cut short" in line for line in done.missing)

    mavlink_only = tmp_path / "mavlink.mcap"
    _write_recording(mavlink_only, 0, zenoh=False)
    done = recording_rrd(mavlink_only, tmp_path / "mavlink.rrd")
    assert done.poses == 0
    assert any("no Zenoh passivity key" in line for line in done.missing)
    assert any("no pose" in line for line in done.missing)
    assert "/plots/missing" in _chunks(tmp_path / "mavlink.rrd")[0]  # the view says what is missing


def test_the_rrd_command_writes_beside_the_recording_and_refuses_bad_input(tmp_path: Path, capsys) -> None:
    from gcs.cli import main

    recording = tmp_path / "flight.mcap"
    _write_recording(recording, 200)
    assert main(["rrd", str(recording)]) == 0
    assert (tmp_path / "flight.rrd").is_file() and f"rerun {tmp_path / 'flight.rrd'}" in capsys.readouterr().out
    assert main(["rrd", str(recording)]) == 2
    assert capsys.readouterr().err.strip().endswith("exists (--force to overwrite it)")
    before = recording.read_bytes()
    for command in ("rrd", "recover"):  # --force never writes over the recording being read
        assert main([command, str(recording), "--out", str(recording), "--force"]) == 2
        assert capsys.readouterr().err.strip().endswith("is the recording itself; write it elsewhere")
    assert recording.read_bytes() == before
    junk = tmp_path / "junk.mcap"
    junk.write_text("not an mcap file")
    assert main(["rrd", str(junk), "--out", str(tmp_path / "j.rrd")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "not an MCAP file" in err and not (tmp_path / "j.rrd").exists()


def test_without_rerun_everything_else_runs_and_one_line_says_what_to_install(tmp_path: Path, monkeypatch, capsys) -> None:
    from gcs.cli import main
    from uavm_sitl.orchestration.report import write_outputs
    from uavm_sitl.orchestration.scenarios import get_scenario
    from uavm_sitl.orchestration.simulate import COLUMNS

    monkeypatch.setitem(sys.modules, "rerun", None)  # as without the view extra: import rerun raises ImportError
    series = {name: np.zeros(3) for name in COLUMNS} | {"t_s": np.array([0.0, 0.001, 0.002])}
    paths = write_outputs(tmp_path, get_scenario("wall"), series, {})
    assert sorted(p.name for p in paths) == ["metrics.json", "timeseries.npz", "wall.png"]
    assert capsys.readouterr().err.strip() == "uavm-sitl: no wall.rrd: the 3D view needs the Rerun SDK: pip install 'uavm-sitl[view]'"
    recording = tmp_path / "r.mcap"
    _write_recording(recording, 10)  # the recorder's /tf and /scene need no Rerun
    assert main(["rrd", str(recording)]) == 2
    assert capsys.readouterr().err.strip() == "uavm-gcs: error: the 3D view needs the Rerun SDK: pip install 'uavm-sitl[view]'"


def test_the_command_line_tools_do_not_import_rerun() -> None:
    code = ("import sys, gcs.cli, gcs.recording, uavm_sitl.orchestration.cli, firmware_sim.io.node, gcs.view.replay, "
            "uavm_sitl.orchestration.report; gcs.cli.build_parser(); print('rerun' in sys.modules)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env={"PYTHONPATH": str(ROOT)}, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "False"
