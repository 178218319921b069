"""MAVLink fuzz campaign against a real ``firmware-sim --speed max`` (issue 5, item 1).

``run_campaign(frames, seed)`` starts the vehicle (:func:`uavm_sitl.orchestration.testing.running_vehicle`,
``--log`` to a temporary directory), binds one UDP socket where the vehicle's GCS
link sends, and sends it :class:`~tests.fuzz.fuzz_frames.FrameGenerator`'s frames at its
GCS link's local port (18570+N), paced in simulation time (at most
:data:`FRAMES_PER_SIM_MS` per millisecond of the vehicle's ``time_boot_ms``, so the
kernel's buffer never drops them before the handlers see them). A "frame" in the
counts is one datagram (a ``packed`` one carries 2-5 MAVLink frames). It returns a
:class:`Report`; :meth:`Report.failures` lists every broken check:

- the process is alive throughout and at the end;
- HEARTBEAT (1 Hz) and ATTITUDE (50 Hz) never paused for more than 1.5x their period in
  simulation time (ATTITUDE by its ``time_boot_ms``; a HEARTBEAT carries no time, so it is
  stamped with the ``time_boot_ms`` of the last timed message before it);
- no non-finite value in any logged state (``firmware_sim.io.flight_log.read_state``);
- every parameter (a full PARAM_REQUEST_LIST) is the same after as before (the
  fuzzer's PARAM_SETs are all invalid);
- every mode change seen in the HEARTBEATs is explained by something received since the
  previous HEARTBEAT: an ACCEPTED COMMAND_ACK of a command that enters that mode
  (:data:`MODE_CAUSES`), a "Failsafe: ..., <that mode>" STATUSTEXT, or "Takeoff complete"
  for AUTO.LOITER;
- the vehicle's stderr has no ``error handling`` traceback (a handler exception) and no
  other traceback.

Limits: the mode is sampled by the 1 Hz HEARTBEAT, so a mode held for less than a second
between two accepted commands is not seen; the fuzzer's PARAM_SETs and SET_MESSAGE_INTERVALs
are constrained as :mod:`tests.fuzz.fuzz_frames` says. :class:`StreamChecks`,
:func:`changed_params`, :func:`check_states` and :func:`handler_errors` do no I/O and are
unit-tested.

Run the long campaign with ``python -m tests.fuzz.mavlink_fuzz --frames 100000 --seed 1``, or split
by seed over Ray with ``--shards K [--address ADDR]`` (:mod:`tests.fuzz.shards`).
"""

from __future__ import annotations

import argparse
import math
import select
import socket
import sys
import tempfile
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from firmware_sim.io.flight_log import read_state
from tests.fuzz.fuzz_frames import IMPLEMENTED_COMMANDS, FrameGenerator
from uavm_sitl.contracts.errors import UavmError
from uavm_sitl.contracts.protocol.dialect import load_dialect
from uavm_sitl.contracts.protocol.px4_modes import Px4Mode
from uavm_sitl.orchestration import testing

_d = load_dialect()
#: Frames sent per millisecond of simulation time at most (the vehicle takes 4 frames of a source per 1 ms step).
FRAMES_PER_SIM_MS = 1
#: Frames sent between two reads of the replies.
BATCH = 16
#: Wall-clock safety net for any single wait (the vehicle's own clock is what is waited on).
WALL_SAFETY_S = 20.0
#: A stream may pause at most this many of its periods (simulation time).
MAX_GAP_PERIODS = 1.5
HEARTBEAT_PERIOD_MS, ATTITUDE_PERIOD_MS = 1000, 20
#: Simulation time the vehicle runs after the last frame before the final checks (a failsafe may act).
SETTLE_MS = 3000
#: The ACCEPTED commands that may put the vehicle in each mode (by PX4 label).
MODE_CAUSES: dict[str, frozenset[int]] = {
    "AUTO.TAKEOFF": frozenset({22, 176}), "AUTO.LAND": frozenset({21, 176}), "AUTO.RTL": frozenset({20, 176}),
    "AUTO.LOITER": frozenset({176, 192}), "AUTO.MISSION": frozenset({176, 300}),
    "OFFBOARD": frozenset({176}), "POSCTL": frozenset({176}),
}  # fmt: skip


@dataclass
class Report:
    """What a campaign sent, what came back and what broke."""

    seed: int
    frames_sent: int = 0
    sent_by_kind: Counter[str] = field(default_factory=Counter)
    replies_by_type: Counter[str] = field(default_factory=Counter)
    acks_by_result: Counter[tuple[int, int]] = field(default_factory=Counter)  # (command, MAV_RESULT)
    statustexts: Counter[str] = field(default_factory=Counter)
    max_heartbeat_gap_ms: int = 0
    max_attitude_gap_ms: int = 0
    sim_ms: int = 0
    wall_s: float = 0.0
    states_checked: int = 0
    params_checked: int = 0
    mode_changes: list[tuple[int, str, str, str]] = field(default_factory=list)  # (t ms, from, to, why)
    handler_errors: list[str] = field(default_factory=list)
    stderr_warnings: list[str] = field(default_factory=list)  # Python warnings the vehicle printed (not failures)
    problems: list[str] = field(default_factory=list)

    def failures(self) -> list[str]:
        """Every broken check (empty: the vehicle survived)."""
        out = list(self.problems)
        if self.max_heartbeat_gap_ms > MAX_GAP_PERIODS * HEARTBEAT_PERIOD_MS:
            out.append(f"HEARTBEAT paused {self.max_heartbeat_gap_ms} ms")
        if self.max_attitude_gap_ms > MAX_GAP_PERIODS * ATTITUDE_PERIOD_MS:
            out.append(f"ATTITUDE paused {self.max_attitude_gap_ms} ms")
        out += [f"handler exception: {e}" for e in self.handler_errors]
        return out

    def _acks_summary(self) -> Counter[tuple[int, int] | str]:
        """ACKs by (command, result), the unimplemented commands folded into one UNSUPPORTED count."""
        out: Counter[tuple[int, int] | str] = Counter()
        for (command, result), n in self.acks_by_result.items():
            out["other commands UNSUPPORTED" if command not in IMPLEMENTED_COMMANDS else (command, result)] += n
        return out

    def summary(self) -> str:
        lines = [
            f"seed {self.seed}: {self.frames_sent} frames in {self.wall_s:.1f} s wall, {self.sim_ms / 1000:.1f} s simulated",
            f"families: {dict(Counter(k.split(':')[0] for k in self.sent_by_kind.elements()))}",
            f"frames per kind: {dict(sorted(self.sent_by_kind.items()))}",
            f"replies by type: {dict(sorted(self.replies_by_type.items()))}",
            f"COMMAND_ACK (command, result): {dict(sorted(self._acks_summary().items(), key=str))}",
            f"distinct STATUSTEXTs: {len(self.statustexts)}",
            f"max gap: HEARTBEAT {self.max_heartbeat_gap_ms} ms, ATTITUDE {self.max_attitude_gap_ms} ms (sim)",
            f"states checked {self.states_checked}, params checked {self.params_checked}",
            f"mode changes: {len(self.mode_changes)}, to {dict(Counter(to for _, _, to, _ in self.mode_changes))}",
            f"vehicle warnings on stderr: {self.stderr_warnings or 'none'}",
            f"failures: {self.failures() or 'none'}",
        ]
        return "\n".join(lines)


class StreamChecks:
    """The checks on the vehicle's replies, message by message (no I/O): feed :meth:`on_message`."""

    def __init__(self, report: Report) -> None:
        self.report = report
        self.sim_ms = -1  # latest time_boot_ms of the vehicle
        self._last_attitude_ms: int | None = None
        self._last_heartbeat_ms: int | None = None
        self.mode: int | None = None
        self._acks: set[int] = set()  # ACCEPTED commands since the last HEARTBEAT
        self._texts: list[str] = []  # STATUSTEXTs since the last HEARTBEAT
        self.param_values: dict[int, tuple[str, float, int]] = {}
        self.param_count: int | None = None

    def on_message(self, msg: Any) -> None:
        kind = msg.get_type()
        if kind == "BAD_DATA":
            self.report.problems.append("vehicle sent a frame that does not parse")
            return
        self.report.replies_by_type[kind] += 1
        if hasattr(msg, "time_boot_ms"):
            self.sim_ms = max(self.sim_ms, int(msg.time_boot_ms))
        if kind == "ATTITUDE":
            t = int(msg.time_boot_ms)
            if self._last_attitude_ms is not None:
                self.report.max_attitude_gap_ms = max(self.report.max_attitude_gap_ms, t - self._last_attitude_ms)
            self._last_attitude_ms = t
        elif kind == "HEARTBEAT":
            self._heartbeat(msg)
        elif kind == "COMMAND_ACK":
            self.report.acks_by_result[(int(msg.command), int(msg.result))] += 1
            if msg.result == _d.MAV_RESULT_ACCEPTED:
                self._acks.add(int(msg.command))
        elif kind == "STATUSTEXT":
            text = msg.text if isinstance(msg.text, str) else msg.text.decode("latin-1")
            self.report.statustexts[text] += 1
            self._texts.append(text)
        elif kind == "PARAM_VALUE":
            name = msg.param_id if isinstance(msg.param_id, str) else msg.param_id.decode("latin-1")
            self.param_values[int(msg.param_index)] = (name, float(msg.param_value), int(msg.param_type))
            self.param_count = int(msg.param_count)

    def _heartbeat(self, msg: Any) -> None:
        t = self.sim_ms  # HEARTBEAT has no time field: the last timed message's
        if self._last_heartbeat_ms is not None:
            self.report.max_heartbeat_gap_ms = max(self.report.max_heartbeat_gap_ms, t - self._last_heartbeat_ms)
        self._last_heartbeat_ms = t
        mode = int(msg.custom_mode)
        if self.mode is not None and mode != self.mode:
            why = self._explain(_label(mode))
            self.report.mode_changes.append((t, _label(self.mode), _label(mode), why))
            if not why:
                self.report.problems.append(f"mode changed {_label(self.mode)} -> {_label(mode)} at {t} ms unexplained")
        self.mode = mode
        self._acks, self._texts = set(), []

    def _explain(self, label: str) -> str:
        """What since the last HEARTBEAT explains entering mode ``label`` ("" if nothing does)."""
        acks = sorted(self._acks & MODE_CAUSES.get(label, frozenset()))
        if acks:
            return f"ACCEPTED command {acks}"
        for text in self._texts:
            failsafe = text.startswith("Failsafe:") and text.rstrip().endswith(label)
            if failsafe or (label == "AUTO.LOITER" and text.startswith("Takeoff complete")):
                return text
        return ""


class _Monitor:
    """The campaign's socket: sends the frames, reads every reply into its :class:`StreamChecks`."""

    def __init__(self, vehicle: testing.RunningVehicle, report: Report) -> None:
        self.vehicle = vehicle
        self.report = report
        self.checks = StreamChecks(report)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 8 << 20)
        self.sock.bind(("127.0.0.1", vehicle.layout.gcs_port))
        self.target = ("127.0.0.1", vehicle.layout.gcs_local)
        self.parser: Any = _d.MAVLink(None)
        self.parser.robust_parsing = True

    @property
    def sim_ms(self) -> int:
        return self.checks.sim_ms

    def close(self) -> None:
        self.sock.close()

    def send(self, data: bytes) -> None:
        try:
            self.sock.sendto(data, self.target)
        except OSError as exc:  # ECONNREFUSED after the vehicle died: the alive check reports it
            self.report.problems.append(f"send failed: {exc}")

    def drain(self, wait_s: float = 0.0) -> None:
        """Read every waiting datagram (waiting up to ``wait_s`` wall seconds for the first)."""
        timeout = wait_s
        while select.select([self.sock], [], [], timeout)[0]:
            timeout = 0.0
            data = self.sock.recv(65535)
            self.parser.buf, self.parser.buf_index = bytearray(), 0
            self.parser.expected_length = _d.HEADER_LEN_V1 + 2
            try:
                messages = self.parser.parse_buffer(data) or []
            except Exception as exc:
                self.report.problems.append(f"undecodable reply: {exc}")
                continue
            for msg in messages:
                self.checks.on_message(msg)

    def wait_sim_ms(self, until_ms: int) -> None:
        """Read replies until the vehicle's clock reaches ``until_ms`` (or it dies / the safety net)."""
        deadline = time.monotonic() + WALL_SAFETY_S
        while self.sim_ms < until_ms:
            self.drain(0.05)
            if self.vehicle.process.poll() is not None:
                self.report.problems.append(f"vehicle exited with {self.vehicle.process.returncode}")
                raise _VehicleDied
            if time.monotonic() > deadline:
                self.report.problems.append(f"vehicle clock stalled at {self.sim_ms} ms (waiting for {until_ms})")
                raise _VehicleDied

    def param_snapshot(self) -> dict[int, tuple[str, float, int]]:
        """Every parameter by index, from a PARAM_REQUEST_LIST (missing ones re-read by index)."""
        mav = _d.MAVLink(_Writer(self), srcSystem=255, srcComponent=190)
        checks = self.checks
        checks.param_values, checks.param_count = {}, None
        mav.param_request_list_send(self.vehicle.system_id, 1)
        count: int | None = None
        deadline = time.monotonic() + WALL_SAFETY_S
        start_ms = self.sim_ms
        while count is None or len(checks.param_values) < count:
            self.wait_sim_ms(self.sim_ms + 100)
            count = checks.param_count
            if count is not None and self.sim_ms - start_ms > 2000:  # lost ones: ask again by index
                for index in sorted(set(range(count)) - set(checks.param_values)):
                    mav.param_request_read_send(self.vehicle.system_id, 1, b"", index)
            if time.monotonic() > deadline:
                self.report.problems.append(f"parameter list incomplete: {len(checks.param_values)} of {count}")
                raise _VehicleDied
        return dict(checks.param_values)


class _Writer:
    def __init__(self, monitor: _Monitor) -> None:
        self._monitor = monitor

    def write(self, data: bytes) -> None:
        self._monitor.send(data)


class _VehicleDied(Exception):
    """The vehicle stopped answering; the report says how."""


def _label(custom_mode: int) -> str:
    try:
        return Px4Mode(custom_mode).label
    except ValueError:
        return f"custom_mode {custom_mode:#x}"


def run_campaign(frames: int, seed: int, log_dir: Path | None = None) -> Report:
    """Send ``frames`` fuzz frames of ``seed`` to a fresh vehicle and check it (see the module docstring)."""
    report = Report(seed)
    with tempfile.TemporaryDirectory(prefix="uavm-fuzz-") as tmp:
        logs = log_dir or Path(tmp) / "log"
        started = time.monotonic()
        with testing.running_vehicle(speed="max", zenoh=False, log_dir=logs) as vehicle:
            monitor = _Monitor(vehicle, report)
            try:
                _fuzz(monitor, vehicle, report, frames, seed)
            except _VehicleDied:
                pass
            finally:
                monitor.close()
                report.sim_ms = monitor.sim_ms
                alive = vehicle.process.poll() is None
                code = vehicle.stop()
                if not alive:
                    report.problems.append(f"vehicle not alive at the end (exit {code})")
                stderr = vehicle.stderr()
                report.handler_errors = handler_errors(stderr)
                report.stderr_warnings = sorted({x.strip() for x in stderr.splitlines() if "Warning" in x})
                if "Traceback" in stderr and not report.handler_errors:
                    report.problems.append("traceback on the vehicle's stderr: " + stderr[stderr.index("Traceback") :][:2000])
        report.wall_s = time.monotonic() - started
        check_states(logs, report)
    return report


def _fuzz(monitor: _Monitor, vehicle: testing.RunningVehicle, report: Report, frames: int, seed: int) -> None:
    monitor.wait_sim_ms(200)  # telemetry flows
    before = monitor.param_snapshot()
    report.params_checked = len(before)
    start_ms = monitor.sim_ms
    generator = FrameGenerator(seed, vehicle.system_id)
    for n, frame in enumerate(generator.frames(frames), start=1):
        monitor.send(frame.data)
        report.frames_sent += 1
        report.sent_by_kind[frame.kind] += 1
        if n % BATCH == 0:
            monitor.drain()
            monitor.wait_sim_ms(start_ms + n // FRAMES_PER_SIM_MS)
    monitor.wait_sim_ms(monitor.sim_ms + SETTLE_MS)
    report.problems += changed_params(before, monitor.param_snapshot())


def changed_params(before: dict[int, tuple[str, float, int]], after: dict[int, tuple[str, float, int]]) -> list[str]:
    """One line per parameter (by index: name, wire value, type) that differs or is missing ``after``."""
    out = []
    for index, value in before.items():
        now = after.get(index)
        same_nan = now is not None and math.isnan(value[1]) and math.isnan(now[1]) and value[::2] == now[::2]
        if now != value and not same_nan:
            out.append(f"parameter {value[0]} changed: {value[1:]!r} -> {now[1:] if now else None!r}")
    return out


def check_states(logs: Path, report: Report) -> None:
    try:
        _, records = read_state(logs)
    except UavmError as exc:
        report.problems.append(f"state log unreadable: {exc}")
        return
    report.states_checked = len(records)
    for record in records:
        if not all(math.isfinite(x) for x in record):
            report.problems.append(f"non-finite state at t = {record[0]!r} s")
            return
    if not records:
        report.problems.append("no state logged")


def handler_errors(stderr: str) -> list[str]:
    """Each ``error handling ...`` log entry of the vehicle with the last line of its traceback."""
    errors: list[str] = []
    lines = stderr.splitlines()
    for i, line in enumerate(lines):
        if "error handling" in line:
            rest = lines[i + 1 :]
            end = next((j for j, x in enumerate(rest) if x.startswith("firmware-sim:")), len(rest))
            block = lines[i + 1 : i + 1 + end]
            errors.append(f"{line.split('firmware-sim: ', 1)[-1]}: {block[-1] if block else '?'}")
    return errors


def main(argv: list[str] | None = None) -> int:
    """``python -m tests.fuzz.mavlink_fuzz --frames N --seed S``: exit 0 when every check passed."""
    p = argparse.ArgumentParser(description="Fuzz a firmware-sim over its real GCS UDP port.")
    p.add_argument("--frames", type=int, default=100_000)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--log", type=Path, default=None, help="keep the vehicle's --log here")
    p.add_argument("--shards", type=int, default=None, metavar="K",
                   help="split the frames over K Ray tasks, shard k with seed SEED+k (tests/fuzz/shards.py)")
    p.add_argument("--address", default=None, help="with --shards: a running Ray cluster (default: a local one)")
    p.add_argument("--temp-dir", type=Path, default=None, help="with --shards: the local Ray cluster's temporary folder")
    args = p.parse_args(argv)
    if args.shards is None:
        report = run_campaign(args.frames, args.seed, args.log)
        print(report.summary())
        return 1 if report.failures() else 0
    from tests.fuzz.shards import run_sharded
    from uavm_sitl.orchestration.fleet.shards import render_outcomes

    try:
        report, outcomes = run_sharded(args.frames, args.seed, args.shards, args.address, args.temp_dir)
    except UavmError as exc:
        print(f"mavlink_fuzz: error: {exc}", file=sys.stderr)
        return 2
    print(report.summary())
    print(render_outcomes(outcomes, "frames"))
    return 1 if report.failures() else 0


if __name__ == "__main__":
    sys.exit(main())
