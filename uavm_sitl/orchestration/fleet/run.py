"""``uavm-sitl fleet N``: N ``firmware-sim`` processes on PX4's multi-instance layout, watched until stopped.

Interface: :class:`FleetOptions` (``.validate()``: UavmError before anything starts) ->
:func:`run_fleet` (blocks; the exit code). What it does:

1. with ``--router``, starts ``uavm-sitl router --listen ENDPOINT`` and waits for its readiness line;
2. starts every vehicle at once (:meth:`~uavm_sitl.orchestration.fleet.layout.Slot.vehicle_args`),
   each one's stderr into ``OUT/vehicle-<sysid>.log`` (the router's into ``OUT/router.log``),
   and waits for every readiness line;
3. prints the endpoint table (or ``--json``: one JSON line) and then one line
   ``uavm-sitl fleet ready: ...`` (what scripts and tests wait for);
4. watches the processes until Ctrl-C or SIGTERM (exit code 0) or until one of them exits:
   that one is named with its exit code and the last line of its log, and the whole fleet is
   stopped (exit code 1): a fleet with a vehicle missing is not the fleet that was asked for;
5. stops every process (SIGTERM, SIGKILL after :data:`STOP_TIMEOUT_S`) and prints one line per
   vehicle: its exit code, simulated time and real-time factor (from its log's last line).

Every process it started is stopped on every way out, a failed start included.
"""

from __future__ import annotations

import json
import select
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import IO

from uavm_sitl.contracts.errors import UavmError
from uavm_sitl.orchestration.fleet.layout import DEFAULT_GCS_PORT, Slot, fleet_layout, render_table
from uavm_sitl.orchestration.folders import make_output_folder

#: Wall seconds every process may take to print its readiness line (all start at once on a shared machine).
READY_TIMEOUT_S = 60.0
#: Wall seconds a process gets to exit after SIGTERM before it is killed.
STOP_TIMEOUT_S = 10.0
#: Largest fleet: each vehicle is a process stepping its own simulation.
MAX_VEHICLES = 64
ENVS = ("none", "wall", "springs")
STARTS = ("hover", "ground")


@dataclass(frozen=True)
class FleetOptions:
    count: int
    env: str = "none"
    speed: str = "1"
    start: str = "hover"
    base_instance: int = 0
    gcs_port: int = DEFAULT_GCS_PORT
    router: str | None = None  # the router's listen endpoint; None: every vehicle a Zenoh peer of its own
    sets: tuple[str, ...] = ()  # KEY=VALUE for every vehicle
    out: Path | None = None
    json: bool = False

    def validate(self) -> list[Slot]:
        """The fleet's slots; UavmError for a bad option (nothing is started)."""
        from firmware_sim.io.mavlink.clock import parse_speed
        from uavm_sitl.contracts.params import ParamSet, parse_assignments
        from uavm_sitl.contracts.protocol.zenoh_schema import check_endpoint

        if not 1 <= self.count <= MAX_VEHICLES:
            raise UavmError(f"a fleet is 1..{MAX_VEHICLES} vehicles, got {self.count}")
        if self.env not in ENVS:
            raise UavmError(f"--env must be one of {', '.join(ENVS)}, got {self.env!r}")
        if self.start not in STARTS:
            raise UavmError(f"--start must be one of {', '.join(STARTS)}, got {self.start!r}")
        parse_speed(self.speed)
        ParamSet(parse_assignments(list(self.sets)))
        connect = None
        if self.router is not None:
            try:
                check_endpoint(self.router)
            except Exception as exc:
                raise UavmError(f"--router {self.router}: {exc}") from None
            connect = router_connect(self.router)
        return fleet_layout(self.count, self.base_instance, self.gcs_port, connect)


def router_connect(listen: str) -> str:
    """Where the vehicles reach a router that listens on ``listen`` (an any-address listener: loopback)."""
    return listen.replace("/0.0.0.0:", "/127.0.0.1:").replace("/[::]:", "/[::1]:")


@dataclass
class _Child:
    """A process of the fleet, its log file and what it printed last."""

    name: str
    process: subprocess.Popen[str]
    log_path: Path
    log: IO[str] = field(repr=False)
    slot: Slot | None = None
    ready_line: str = ""

    def last_log_line(self) -> str:
        self.log.flush()
        lines = [x for x in self.log_path.read_text(errors="replace").splitlines() if x.strip()]
        return lines[-1].strip() if lines else "(nothing logged)"


def vehicle_command(slot: Slot, options: FleetOptions) -> list[str]:
    """The ``firmware-sim`` command line of one vehicle of the fleet."""
    cmd = [sys.executable, "-m", "firmware_sim.io.node", *slot.vehicle_args(), "--speed", options.speed,
           "--env", options.env, "--start", options.start]  # fmt: skip
    for assignment in options.sets:
        cmd += ["--set", assignment]
    return cmd


def router_command(listen: str) -> list[str]:
    return [sys.executable, "-m", "uavm_sitl.orchestration.cli", "router", "--listen", listen]


def run_fleet(options: FleetOptions) -> int:
    """Start the fleet, print its table, watch it until stopped (0) or a process exits (1)."""
    slots = options.validate()
    out = options.out if options.out is not None else Path("runs") / f"fleet-{datetime.now().strftime('%Y%m%d-%H%M%S')}"
    make_output_folder(out)
    children: list[_Child] = []
    code = 0
    try:
        try:
            with _stopping(children):
                _start(children, slots, options, out)
                _announce(slots, options, out)
                code = _watch(children)
        except KeyboardInterrupt:
            print(f"uavm-sitl fleet: stopped {_vehicles(len(slots))}", file=sys.stderr, flush=True)
        _summary(children)
    finally:
        for child in children:
            child.log.close()
    return code


def _start(children: list[_Child], slots: list[Slot], options: FleetOptions, out: Path) -> None:
    """The router (if any), ready; then every vehicle at once, all ready. ``children`` grows as they start."""
    if options.router is not None:
        router = _spawn("router", router_command(options.router), out / "router.log", None)
        children.append(router)
        _await_ready([router], "uavm-sitl router ready")
    for slot in slots:
        children.append(_spawn(f"vehicle {slot.system_id}", vehicle_command(slot, options),
                               out / f"vehicle-{slot.system_id}.log", slot))  # fmt: skip
    _await_ready([c for c in children if c.slot is not None], "firmware-sim ready")


def _announce(slots: list[Slot], options: FleetOptions, out: Path) -> None:
    if options.json:
        print(json.dumps({"vehicles": [s.row() for s in slots], "router": options.router, "logs": str(out)}))
    else:
        print(render_table(slots))
    ids = f"{slots[0].system_id}..{slots[-1].system_id}" if len(slots) > 1 else str(slots[0].system_id)
    zenoh = f"zenoh router {options.router}" if options.router is not None else "zenoh peers"
    print(f"uavm-sitl fleet ready: {_vehicles(len(slots))}, system ids {ids}, speed {options.speed}, {zenoh}; "
          f"logs in {out}; Ctrl-C stops them", flush=True)  # fmt: skip


def _vehicles(count: int) -> str:
    return f"{count} vehicle{'' if count == 1 else 's'}"


def _spawn(name: str, cmd: list[str], log_path: Path, slot: Slot | None) -> _Child:
    log = log_path.open("w+", encoding="utf-8")
    try:
        process = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=log, stdin=subprocess.DEVNULL, text=True)
    except BaseException:
        log.close()
        raise
    return _Child(name, process, log_path, log, slot)


def _await_ready(children: list[_Child], prefix: str) -> None:
    """Until every child printed its line starting with ``prefix``; UavmError naming one that exited or hung."""
    waiting = {c.process.stdout: c for c in children if c.process.stdout is not None}
    deadline = time.monotonic() + READY_TIMEOUT_S
    while waiting:
        if time.monotonic() > deadline:
            names = ", ".join(c.name for c in waiting.values())
            raise UavmError(f"fleet: {names} not ready within {READY_TIMEOUT_S:g} s")
        readable, _, _ = select.select(list(waiting), [], [], 0.5)
        for stream in readable:
            child = waiting[stream]
            line = stream.readline()
            if line.startswith(prefix):
                child.ready_line = line.strip()
                del waiting[stream]
            elif not line:
                child.process.wait(timeout=STOP_TIMEOUT_S)
                raise UavmError(f"fleet: {child.name} did not start (exit {child.process.returncode}): "
                                f"{child.last_log_line()}")  # fmt: skip


def _watch(children: list[_Child]) -> int:
    """Until one child exits (its stdout ends): that one reported, 1. Ctrl-C or SIGTERM end it first."""
    streams = {c.process.stdout: c for c in children if c.process.stdout is not None}
    while True:
        readable, _, _ = select.select(list(streams), [], [], 1.0)
        for stream in readable:
            if stream.readline():
                continue  # a vehicle prints nothing after its readiness line; anything else is ignored
            child = streams[stream]
            child.process.wait(timeout=STOP_TIMEOUT_S)
            print(f"uavm-sitl fleet: {child.name} exited with code {child.process.returncode}: {child.last_log_line()}; "
                  "stopping the fleet", file=sys.stderr, flush=True)  # fmt: skip
            return 1


@contextmanager
def _stopping(children: list[_Child]) -> Iterator[None]:
    """Stop every child on the way out, however it is left; a second Ctrl-C cannot cut the stop short."""
    try:
        yield
    finally:
        previous = {sig: signal.signal(sig, signal.SIG_IGN) for sig in (signal.SIGINT, signal.SIGTERM)}
        try:
            _stop_all(children)
        finally:
            for sig, handler in previous.items():
                signal.signal(sig, handler)


def _stop_all(children: list[_Child]) -> None:
    for child in reversed(children):  # vehicles first, the router they publish through last
        if child.process.poll() is None:
            child.process.send_signal(signal.SIGTERM)
    deadline = time.monotonic() + STOP_TIMEOUT_S
    for child in children:
        try:
            child.process.wait(timeout=max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            child.process.kill()
            child.process.wait()
        if child.process.stdout is not None:
            child.process.stdout.close()
        child.log.flush()


def _summary(children: list[_Child]) -> None:
    """One line per vehicle: its exit code and its log's last line (the simulated time and real-time factor)."""
    for child in children:
        if child.slot is not None:
            last = child.last_log_line().removeprefix("firmware-sim: ")
            print(f"uavm-sitl fleet: {child.name} exit {child.process.returncode}: {last}", file=sys.stderr, flush=True)
