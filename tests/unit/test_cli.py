"""The ``uavm-sitl`` command line, run as a user would (a real subprocess)."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest


def _cli(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "uavm_sitl.orchestration.cli", *args], capture_output=True, text=True, cwd=cwd, timeout=300
    )


def test_model_prints_path_mass_com_and_limits() -> None:
    out = _cli("model")
    assert out.returncode == 0, out.stderr
    assert "uavm.urdf" in out.stdout and "total mass" in out.stdout and "CoM" in out.stdout
    assert out.stdout.count("deg") >= 12


def test_params_lists_what_a_change_in_flight_rebuilds() -> None:
    rows = {r["name"]: r for r in json.loads(_cli("params", "--json").stdout)}
    assert rows["UAV_DZ"]["live"] == "uav_gains" and rows["SIM_DT"]["live"] is None and rows["PC_Z_EN"]["live"] == "passivity_ports"
    lines = {line.split()[0]: line for line in _cli("params").stdout.splitlines()}
    assert " uav_gains " in lines["UAV_DZ"] and " start " in lines["ENV_WALL_X"] and set(lines) == set(rows)


def test_scenario_writes_metrics_series_and_figure(tmp_path: Path) -> None:
    out = _cli("scenario", "wall", "--duration", "1.0", "--out", str(tmp_path / "w"), "--no-progress")
    assert out.returncode == 0, out.stderr
    metrics = json.loads((tmp_path / "w" / "metrics.json").read_text())
    for key in (
        "scenario", "sim_time_s", "wall_time_s", "real_time_factor", "first_contact_time_s",
        "max_uav_position_deviation_m", "final_uav_position_error_m", "final_ee_position_error_m",
        "final_roll_rad", "final_pitch_rad", "pc_z_active_steps", "pc_w_active_steps", "min_E_obs_z_J",
        "min_E_obs_w_J", "E_z0_J", "E_w0_J", "initial_port_energy_J", "max_port_energy_J", "converged",
    ):
        assert key in metrics
    assert metrics["sim_time_s"] == pytest.approx(1.0)
    series = np.load(tmp_path / "w" / "timeseries.npz")
    assert series["t_s"].size == 1000 and "force_x_N" in series and "E_obs_z_J" in series
    assert (tmp_path / "w" / "wall.png").stat().st_size > 10_000


@pytest.mark.parametrize(
    "args, message",
    [
        (("scenario", "nope"), "unknown scenario"),
        (("scenario", "wall", "--set", "NOPE=1"), "unknown parameter 'NOPE'"),
        (("scenario", "wall", "--set", "EE_KP_T=nan"), "EE_KP_T"),
        (("scenario", "wall", "--set", "EE_KP_T=-5"), "EE_KP_T"),
        (("scenario", "wall", "--set", "EE_KP_T"), "KEY=VALUE"),
        (("scenario", "wall", "--duration", "-1"), "--duration"),
    ],
)
def test_user_errors_exit_2_with_one_line(tmp_path: Path, args: tuple[str, ...], message: str) -> None:
    out = _cli(*args, "--out", str(tmp_path / "o"))
    assert out.returncode == 2
    assert message in out.stderr
    assert "Traceback" not in out.stderr and len(out.stderr.strip().splitlines()) == 1


def test_bench_vehicle_set_refuses_a_bad_parameter_before_it_runs() -> None:
    out = _cli("bench", "--vehicle", "--vehicle-set", "NOPE=1")
    assert out.returncode == 2
    assert "unknown parameter 'NOPE'" in out.stderr and len(out.stderr.strip().splitlines()) == 1


def test_bench_reports_step_floor_ratio_and_rtf() -> None:
    out = _cli("bench", "--json", "--steps", "200", "--repeats", "1")
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout)
    assert {"step_us", "floor_us", "ratio", "real_time_factor"} <= result.keys()
    assert result["step_us"] > result["floor_us"] > 0


def _ignore_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # as a non-interactive shell starts `cmd &`


def _block_sigint() -> None:
    signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})  # as a Ray worker's threads


@pytest.mark.parametrize("inherited", [_ignore_sigint, _block_sigint], ids=["ignored", "blocked"])
def test_sigint_stops_a_command_whatever_its_parent_left(tmp_path: Path, inherited: Callable[[], None]) -> None:
    """A SIGINT ignored or blocked by the parent still stops the command: it undoes both first."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "uavm_sitl.orchestration.cli", "scenario", "springs", "--out", str(tmp_path / "i"), "--no-progress"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=inherited,  # noqa: PLW1509
    )  # fmt: skip
    assert proc.stderr is not None
    assert "running springs" in proc.stderr.readline()
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr


@pytest.mark.parametrize("signum", ["SIGINT", "SIGTERM"])
def test_ctrl_c_keeps_what_was_recorded(tmp_path: Path, signum: str) -> None:
    import signal

    out_dir = tmp_path / "i"
    proc = subprocess.Popen(
        [sys.executable, "-m", "uavm_sitl.orchestration.cli", "scenario", "springs", "--out", str(out_dir), "--no-progress"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    assert proc.stderr is not None
    started = proc.stderr.readline()  # printed once the first step is recorded
    assert "running springs" in started
    proc.send_signal(getattr(signal, signum))
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr
    metrics = json.loads((out_dir / "metrics.json").read_text())
    assert metrics["stopped_early"].startswith("interrupted")
    series = np.load(out_dir / "timeseries.npz")
    assert 0 < series["t_s"].size < 90_000
    if series["t_s"].size > 1:
        assert metrics["sim_time_s"] == pytest.approx(series["t_s"].size * 1e-3)
