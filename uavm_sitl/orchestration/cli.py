"""``uavm-sitl``: the orchestration command line.

    uavm-sitl model                         the shipped URDF: path, mass, CoM, joint limits
    uavm-sitl params [--json]               the parameter registry: units, bounds, what a change in flight rebuilds
    uavm-sitl scenario NAME [--out DIR] [--duration S] [--set KEY=VALUE ...]
    uavm-sitl bench [--json] [--steps N] [--vehicle] [--vehicle-view] [--vehicle-seconds S] [--vehicle-runs N] [--vehicle-set K=V]
    uavm-sitl demo [--speed X|max] [--sensed]
    uavm-sitl soak [--sim-s S] [--seed N] [--env ENV] [--out DIR] [--window-s S] [--json FILE] [--shards K [--address ADDR]]
    uavm-sitl router [--listen EP] [--zenoh-auth FILE [--sysid N ...]] [--write-config DIR]
    uavm-sitl report RECORDING --out DIR [--scenario NAME]   figures and metrics.json from a recording
    uavm-sitl fleet N [--env ENV] [--speed X] [--router [EP]] [--base-instance B]   N vehicles (docs/fleet.md)
    uavm-sitl campaign FILE.yaml [--out DIR] [--address ADDR] [--workers N] [--resume] | --report DIR
    uavm-sitl compile                                        compile the control step's kernels into numba's cache

User errors (unknown scenario or parameter, invalid value, unwritable output)
print one line and exit with code 2; no stack trace.
"""

from __future__ import annotations

import argparse
import json
import math
import signal
import sys
from pathlib import Path
from types import FrameType
from typing import Any

from uavm_sitl.contracts.errors import UavmError
from uavm_sitl.contracts.params import PARAMETERS, ParamSet, parse_assignments
from uavm_sitl.contracts.stop_signals import make_stop_signals_deliverable
from uavm_sitl.orchestration import fleet
from uavm_sitl.orchestration.folders import make_output_folder
from uavm_sitl.orchestration.scenarios import SCENARIOS, get_scenario

EXIT_USAGE = 2


def _build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="uavm-sitl", description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)

    sub.add_parser("model", help="print the shipped URDF's path, total mass, CoM and joint limits")

    p_params = sub.add_parser("params", help="list every parameter with default, bounds, unit and what a change in flight rebuilds (start: fixed at start)")
    p_params.add_argument("--json", action="store_true", help="machine-readable output")

    p_scen = sub.add_parser("scenario", help="run one of the paper's scenarios headless")
    p_scen.add_argument("name", help=f"one of: {', '.join(SCENARIOS)}")
    p_scen.add_argument("--out", type=Path, default=None, help="output folder (default ./runs/NAME)")
    p_scen.add_argument("--duration", type=float, default=None, help="simulated seconds (default: the scenario's)")
    p_scen.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a parameter")
    p_scen.add_argument("--params", type=Path, default=None, help="YAML file of NAME: value overrides")
    p_scen.add_argument("--no-progress", action="store_true", help="no progress bar")

    p_bench = sub.add_parser("bench", help="time the full control step against the bare Pinocchio floor")
    p_bench.add_argument("--json", action="store_true", help="print JSON with step_us, floor_us, ratio, real_time_factor")
    p_bench.add_argument("--steps", type=int, default=3000, help="steps per timing repeat (default 3000)")
    p_bench.add_argument("--repeats", type=int, default=5, help="repeats; the median is reported (default 5)")
    p_bench.add_argument("--vehicle", action="store_true", help="also time firmware-sim --speed max (MAVLink + Zenoh)")
    p_bench.add_argument("--vehicle-seconds", type=float, default=20.0, help="simulated seconds per vehicle run (default 20)")
    p_bench.add_argument("--vehicle-runs", type=int, default=3, help="vehicle runs; the median is reported (default 3)")
    p_bench.add_argument("--vehicle-set", action="append", default=[], metavar="KEY=VALUE",
                         help="a parameter of the vehicle in --vehicle (repeatable), e.g. SIM_SENSED=0 for the ideal "
                         "sensing (its default is the sensed chain)")  # fmt: skip
    sub.add_parser("compile", help="compile the control step's kernels into numba's cache (make setup runs it once)")
    p_bench.add_argument("--vehicle-view", action="store_true",
                         help="also time the vehicle with uavm-gcs view --web attached against without (and count the "
                         "Zenoh records the view lost); --vehicle-seconds and --vehicle-runs apply")  # fmt: skip
    p_bench.add_argument("--view-rate", type=float, default=30.0, metavar="HZ",
                         help="the view's display rate in --vehicle-view (default 30, as uavm-gcs view)")
    p_demo = sub.add_parser("demo", help="fly the wall task end to end: vehicle, mission, recording, report in runs/")
    p_demo.add_argument("--speed", default="max", help="the vehicle's simulation speed (default max)")
    p_demo.add_argument("--sensed", action="store_true",
                        help="fly on the sensed chain (SIM_SENSED=1: sensors, estimator, actuators) instead of the paper's ideal sensing")
    # --- soak (uavm_sitl/orchestration/soak/) ---
    p_soak = sub.add_parser("soak", help="fly firmware-sim --speed max for a long time and check links, rates, memory")
    p_soak.add_argument("--sim-s", type=float, default=3600.0, help="simulated seconds to fly (default 3600)")
    p_soak.add_argument("--seed", type=int, default=0, help="seed of the mission loops (default 0)")
    p_soak.add_argument("--env", default="wall", help="the vehicle's environment: none, wall, springs (default wall)")
    p_soak.add_argument("--out", type=Path, default=None, help="folder for recordings and logs (default ./runs/soak-...)")
    p_soak.add_argument("--window-s", type=float, default=60.0, help="rate-check window in simulated s (default 60)")
    p_soak.add_argument("--json", type=Path, default=None, metavar="FILE", help="also write the report as JSON")
    fleet.add_shard_options(p_soak)  # --shards K [--address ADDR] [--temp-dir DIR]: split by seed over Ray
    # --- end soak ---
    p_router = sub.add_parser("router", help="a Zenoh router for vehicles on several machines, optionally locked down")
    p_router.add_argument("--listen", default=None, metavar="ENDPOINT",
                          help="where vehicles and subscribers connect (default tcp/0.0.0.0:7447)")  # fmt: skip
    p_router.add_argument("--zenoh-auth", type=Path, default=None, metavar="FILE",
                          help="the vehicle's access file (with its vehicle: credentials): users and an ACL")  # fmt: skip
    p_router.add_argument("--sysid", type=int, action="append", default=[], metavar="N",
                          help="guard vehicle N's keys (repeatable; default every system id)")  # fmt: skip
    p_router.add_argument("--write-config", type=Path, default=None, metavar="DIR",
                          help="write router.json5 and its dictionary for zenohd into DIR instead of running")  # fmt: skip
    from uavm_sitl.orchestration import recording_report

    recording_report.register(sub)
    fleet.register(sub)
    from uavm_sitl.orchestration import campaign  # --- campaign (uavm_sitl/orchestration/campaign/) ---

    campaign.register(sub)
    return parser


def _terminate(signum: int, frame: FrameType | None) -> None:
    raise KeyboardInterrupt  # SIGTERM unwinds like Ctrl-C: demo and soak stop every process they started


def main(argv: list[str] | None = None) -> int:
    make_stop_signals_deliverable()
    args = _build_parser().parse_args(argv)
    signal.signal(signal.SIGTERM, _terminate)
    try:
        return int(args.run(args)) if hasattr(args, "run") else _COMMANDS[args.command](args)
    except UavmError as exc:
        print(f"uavm-sitl: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("uavm-sitl: interrupted", file=sys.stderr)
        return 130


def _cmd_model(args: argparse.Namespace) -> int:
    from firmware_sim.core.arm_poses import X_E_INITIAL
    from firmware_sim.core.model import load_model, solve_arm_ik

    uavm = load_model()
    q_m = solve_arm_ik(uavm, X_E_INITIAL)
    com = uavm.com_in_fuselage(q_m)
    print(f"URDF:        {uavm.urdf_path}")
    print(f"total mass:  {uavm.total_mass:.3f} kg (UAV 37.6 kg + arm and tool)")
    print(f"CoM in {{f}}:  [{com[0]:+.4f}, {com[1]:+.4f}, {com[2]:+.4f}] m at x_e(0) = {X_E_INITIAL.tolist()}")
    print("joint limits:")
    for name, lo, hi, q in zip(uavm.arm_joint_names, uavm.arm_lower, uavm.arm_upper, q_m, strict=False):
        print(f"  {name}: [{math.degrees(lo):+7.1f}, {math.degrees(hi):+7.1f}] deg   at x_e(0): {math.degrees(q):+7.2f} deg")
    return 0


def _cmd_params(args: argparse.Namespace) -> int:
    if args.json:
        rows = [vars(p) for p in PARAMETERS.values()]
        print(json.dumps(rows, indent=2))
        return 0
    for p in PARAMETERS.values():  # in flight: what a change rebuilds, or "start" (fixed at start)
        print(f"{p.name:<16} {p.default:>10g}  [{p.min:g}, {p.max:g}] {p.unit:<12} {p.live or 'start':<16} {p.doc}")
    return 0


def _cmd_scenario(args: argparse.Namespace) -> int:
    from uavm_sitl.orchestration.report import compute_metrics, write_outputs
    from uavm_sitl.orchestration.simulate import run_scenario

    scenario = get_scenario(args.name)
    params = ParamSet()
    if args.params is not None:
        params.load(args.params)
    params.update(parse_assignments(args.set))
    out = args.out if args.out is not None else Path("runs") / scenario.name
    make_output_folder(out)
    duration = scenario.duration_s if args.duration is None else args.duration

    with _progress(not args.no_progress and sys.stderr.isatty(), duration, scenario.name) as update:
        result = run_scenario(scenario, params, duration_s=args.duration, progress=_announce_start(update, scenario.name, duration, out))
    if result.series["t_s"].size == 0:
        raise UavmError(f"the run stopped before it recorded anything: {result.stopped}")
    metrics = compute_metrics(scenario, result.series, result.wall_time_s)
    metrics["parameters_changed"] = params.changed()
    metrics["stopped_early"] = result.stopped
    paths = write_outputs(out, scenario, result.series, metrics, wall_x=params["ENV_WALL_X"])
    print(json.dumps({k: metrics[k] for k in _SUMMARY_KEYS}, indent=2))
    for path in paths:
        print(f"wrote {path}")
    if result.stopped is not None:
        print(f"uavm-sitl: the run stopped early ({result.stopped}); what was recorded is saved", file=sys.stderr)
        return 130 if result.stopped.startswith("interrupted") else EXIT_USAGE
    return 0


_SUMMARY_KEYS = (
    "scenario",
    "sim_time_s",
    "real_time_factor",
    "first_contact_time_s",
    "max_uav_position_deviation_m",
    "final_uav_position_error_m",
    "pc_z_active_steps",
    "pc_w_active_steps",
    "min_E_obs_z_J",
    "min_E_obs_w_J",
    "max_port_energy_J",
    "converged",
)


def _announce_start(update: Any, name: str, duration: float, out: Path) -> Any:
    """Wrap the progress callback so that the first step prints one 'running' line on stderr."""
    started = False

    def report(t: float) -> None:
        nonlocal started
        if not started:
            started = True
            print(f"uavm-sitl: running {name} for {duration:g} s of simulation into {out}", file=sys.stderr, flush=True)
        if update is not None:
            update(t)

    return report


class _progress:
    """A rich progress bar in simulated seconds, or nothing when not on a terminal."""

    def __init__(self, enabled: bool, total_s: float, label: str) -> None:
        self.enabled = enabled
        self.total = total_s
        self.label = label
        self._bar: Any = None

    def __enter__(self) -> Any:
        if not self.enabled:
            return None
        from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

        self._bar = Progress(
            TextColumn("{task.description}"),
            BarColumn(),
            TextColumn("{task.completed:.1f}/{task.total:.0f} s sim"),
            TimeRemainingColumn(),
            transient=True,
        )
        self._bar.__enter__()
        task = self._bar.add_task(self.label, total=self.total)
        return lambda t: self._bar.update(task, completed=t)

    def __exit__(self, *exc: object) -> None:
        if self._bar is not None:
            self._bar.__exit__(*exc)


def _cmd_bench(args: argparse.Namespace) -> int:
    from uavm_sitl.orchestration.bench import bench_core, bench_vehicle, bench_vehicle_view

    if args.steps < 100 or args.repeats < 1:
        raise UavmError("--steps must be >= 100 and --repeats >= 1")
    vehicle = args.vehicle or args.vehicle_view
    if vehicle and not (math.isfinite(args.vehicle_seconds) and args.vehicle_seconds >= 1 and args.vehicle_runs >= 1):
        raise UavmError("--vehicle-seconds must be >= 1 and --vehicle-runs >= 1")
    if not 1.0 <= args.view_rate <= 60.0:
        raise UavmError(f"--view-rate must be 1..60 Hz, got {args.view_rate}")
    if args.vehicle_set:
        ParamSet().update(parse_assignments(args.vehicle_set))  # a bad name or value fails before anything runs
    result = bench_core(steps=args.steps, repeats=args.repeats)
    if args.vehicle:
        result |= bench_vehicle(args.vehicle_seconds, args.vehicle_runs, args.vehicle_set)
    if args.vehicle_view:
        result |= bench_vehicle_view(args.vehicle_seconds, args.vehicle_runs, args.view_rate)
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print(f"full step   {result['step_us']:8.2f} us  (kinematics, 3 controllers, PO/PC, environment, ABA, integrate)")
        print(f"sensed step {result['sensed_step_us']:8.2f} us  (SIM_SENSED=1: sensors, estimator, actuators; "
              f"{result['sensed_over_ideal']:.2f}x the full step)")
        print(f"floor       {result['floor_us']:8.2f} us  (the bare Pinocchio calls the step makes)")
        print(f"ratio       {result['ratio']:8.2f}")
        print(f"recorded    {result['recorded_step_us']:8.2f} us  (uavm-sitl scenario wall: one row per step; "
              f"{result['recorded_over_step']:.2f}x the full step)")
        print(f"real-time factor at {result['control_rate_hz']:.0f} Hz: {result['real_time_factor']:.1f}")
        if args.vehicle:
            runs = ", ".join(f"{f:.2f}" for f in result["vehicle_runs"])
            print(f"firmware-sim --speed max (MAVLink + Zenoh): real-time factor {result['vehicle_real_time_factor']:.1f}"
                  f"  (median of {runs}); Zenoh records lost by its subscriber {result['vehicle_zenoh_records_lost']}")
            pair = ", ".join(f"{f:.2f}" for f in result["two_vehicles_over_lone"])
            subscribed = ", ".join(f"{f:.2f}" for f in result["two_subscribed_vehicles_over_lone"])
            print(f"two vehicles at once: each at {pair} of a lone vehicle's real-time factor"
                  f" (nobody subscribing; with a Zenoh subscriber each: {subscribed})")
        if args.vehicle_view:
            viewed = ", ".join(f"{f:.2f}" for f in result["view_runs"])
            alone = ", ".join(f"{f:.2f}" for f in result["view_alone_runs"])
            print(f"with uavm-gcs view --web attached: real-time factor {result['view_vehicle_real_time_factor']:.1f}"
                  f" (runs {viewed}) against {result['view_alone_real_time_factor']:.1f} alone (runs {alone}):"
                  f" {result['view_ratio']:.2f} of it; Zenoh records lost by the view {result['view_records_lost']},"
                  f" state records {result['view_state_records']} of {result['view_steps']} steps")  # fmt: skip
    return 0


def _cmd_compile(args: argparse.Namespace) -> int:
    from uavm_sitl.orchestration.compile import compile_kernels

    seconds = compile_kernels()
    print(f"uavm-sitl: the control step's kernels are compiled and cached ({seconds:.1f} s)")
    return 0


def _cmd_demo(args: argparse.Namespace) -> int:
    from firmware_sim.io.mavlink.clock import parse_speed
    from uavm_sitl.orchestration.demo import run_demo

    parse_speed(args.speed)  # a bad value fails before anything starts
    run = run_demo(Path.cwd(), args.speed, sensed=args.sensed)
    metrics = json.loads((run / "report" / "metrics.json").read_text())
    contact = metrics.get("first_contact_time_s")
    print(f"uavm-sitl demo: first contact at {contact:.3f} s, UAV pushed back {metrics['max_uav_position_deviation_m']:.3f} m,"
          f" PC active {metrics['pc_z_active_steps'] + metrics['pc_w_active_steps']} steps" if contact is not None
          else "uavm-sitl demo: no contact recorded")  # fmt: skip
    rrd = run / "report" / "wall.rrd"
    if rrd.is_file():
        print(f"uavm-sitl demo: the 3D view: rerun {rrd}   (Foxglove/Lichtblick: open {run / 'flight.mcap'})")
    print(run)
    return 0


# --- soak (uavm_sitl/orchestration/soak/) ---
def _cmd_soak(args: argparse.Namespace) -> int:
    from uavm_sitl.orchestration.soak import SoakOptions, check_json_path, run_soak, write_json

    options = SoakOptions(sim_s=args.sim_s, seed=args.seed, env=args.env, out=args.out, window_s=args.window_s)
    if fleet.shard_request(args):  # uavm_sitl/orchestration/fleet/soak_shards.py
        from uavm_sitl.orchestration.fleet.soak_shards import run_sharded_soak

        return run_sharded_soak(options, args.shards, args.address, args.temp_dir, args.json)
    options.validate()
    if args.json is not None:
        check_json_path(args.json)
    report = run_soak(options)
    print(report.render())
    if args.json is not None:
        write_json(report, args.json)
    return 0 if report.passed else 1
# --- end soak ---


def _cmd_router(args: argparse.Namespace) -> int:
    from uavm_sitl.transport import router
    from uavm_sitl.transport.zenoh_security import load_access

    listen = args.listen or router.DEFAULT_LISTEN
    access = None if args.zenoh_auth is None else load_access(args.zenoh_auth)
    if args.sysid and access is None:
        raise UavmError("--sysid chooses whose keys --zenoh-auth guards; give --zenoh-auth too")
    sysids = router.check_sysids(args.sysid)
    if args.write_config is not None:
        if access is None:
            raise UavmError("--write-config writes the access-controlled configuration: give --zenoh-auth")
        config, dictionary = router.write_config(args.write_config, listen, access, sysids)
        print(f"wrote {config} and {dictionary} (mode 0600): zenohd -c {config}")
        return 0
    router.run_router(listen, access, sysids, ready=lambda line: print(line, flush=True))
    return 0


_COMMANDS = {"model": _cmd_model, "params": _cmd_params, "scenario": _cmd_scenario, "bench": _cmd_bench,
             "demo": _cmd_demo, "soak": _cmd_soak, "router": _cmd_router, "compile": _cmd_compile}  # fmt: skip

if __name__ == "__main__":
    sys.exit(main())
