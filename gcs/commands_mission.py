"""``uavm-gcs mission upload | download | run``: mission files (:mod:`gcs.mission_file`) over MAVSDK's mission_raw.

- upload FILE: the file validated completely before anything is sent
  (:class:`~gcs.mission_file.MissionFileError` "file:line: reason", exit 2); then, on the
  vehicle, in this order: refused if it is flying a mission (MISSION_CURRENT active in
  AUTO.MISSION: the vehicle would refuse the upload after the parameters were set);
  ``vehicle.requires`` read and compared (a mismatch is exit 2, nothing changed);
  ``vehicle.params`` set and read back; the items (:func:`~gcs.mission_file.to_mission_items`,
  LOCAL_NED: no home needed) uploaded with ``mission_raw.upload_mission``.
- download FILE: ``mission_raw.download_mission``, converted with
  :func:`~gcs.mission_file.from_mission_items` (the vehicle's HOME_POSITION for items in
  global frames) and written with :func:`~gcs.mission_file.dump_mission` (``-``: stdout).
- run FILE: upload, arm if the vehicle is disarmed on the ground, ``mission_raw.start_mission``,
  then follow it (:class:`~gcs.commands_logic.MissionFollower`) with a progress bar on a
  terminal (items reached / total, the current item, simulation time, contact force) or a
  line per event otherwise, the vehicle's STATUSTEXTs shown as they come. Exit 0 when it
  finished (and, ending with land or rtl, the vehicle is down and disarmed); 1
  (:class:`~gcs.errors.VehicleFailed`) on a failsafe, the vehicle leaving AUTO.MISSION or
  disarming in the air, or ``--sim-timeout`` seconds of simulation time
  (default :func:`~gcs.commands_logic.mission_budget_s`). Ctrl-C stops following (exit 130);
  the vehicle goes on with its mission.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

from gcs import mission_file as mf
from gcs.commands_flight import CONFIRM_S, vehicle_home
from gcs.commands_logic import (
    MissionFollower,
    ends_on_ground,
    f32,
    item_label,
    mission_budget_s,
    show_value,
    spec_of,
)
from gcs.commands_params import get_value, set_checked, write_file
from gcs.errors import Refused, VehicleFailed
from gcs.link import Link, SimClock
from uavm_sitl.contracts.errors import UavmError
from uavm_sitl.contracts.protocol.enums import MissionMode, MissionState

MISSION_CURRENT_WAIT_S = 2.5  # simulation seconds (MISSION_CURRENT streams at 1 Hz)


def _name(plan: mf.MissionPlan, file: str) -> str:
    return plan.name or Path(file).stem


async def _mission_current(link: Link, clock: SimClock) -> dict[str, Any] | None:
    watch = link.watch(link.messages("MISSION_CURRENT"))
    try:
        await clock.until(lambda: watch.count > 0, MISSION_CURRENT_WAIT_S, lambda: "")
    except VehicleFailed:
        return None
    return watch.latest


async def prepare_and_upload(link: Link, plan: mf.MissionPlan, file: str) -> None:
    """Check the vehicle can take ``plan`` (not flying a mission, ``requires`` met), set its ``params``, upload."""
    from mavsdk.asyncio.plugins.mission_raw import MissionItem

    clock = await link.clock()
    current = await _mission_current(link, clock)
    if current is not None and current.get("mission_state") == MissionState.ACTIVE and current.get("mission_mode") == MissionMode.ACTIVE:
        raise Refused(f"mission upload refused: vehicle {link.system_id} is flying a mission (item {current['seq']});"
                      " switch it to hold first (uavm-gcs hold)")  # fmt: skip
    for name, wanted in plan.requires:
        spec = spec_of(name)
        have = await get_value(link, spec)
        same = int(have) == int(wanted) if spec.type == "int" else f32(have) == f32(wanted)
        if not same:
            raise Refused(f"{file}: vehicle.requires {name}: {show_value(spec, wanted)}, but vehicle {link.system_id} has"
                          f" {show_value(spec, have)} (fixed at its start: firmware-sim --set {name}={show_value(spec, wanted)})")  # fmt: skip
    if plan.params:
        await set_checked(link, dict(plan.params))
    # MAVSDK refuses a mission without exactly one current item (CURRENT_INVALID): the first, where it starts
    items = [MissionItem(*replace(fields, current=int(fields.seq == 0)).raw) for fields in mf.to_mission_items(plan)]
    await link.request(f"mission upload of {file}", lambda: link.mission_raw.upload_mission(items))


async def run_upload(args: argparse.Namespace) -> int:
    plan = mf.load_mission(args.file)  # before anything is sent (exit 2 with file:line)
    async with Link(args.connect, args.timeout) as link:
        await link.dialect()
        await prepare_and_upload(link, plan, args.file)
        params = f", {len(plan.params)} parameters set" if plan.params else ""
        print(f"mission {_name(plan, args.file)}: {len(plan.items)} items uploaded to vehicle {link.system_id}{params}")
    return 0


async def run_download(args: argparse.Namespace) -> int:
    async with Link(args.connect, args.timeout) as link:
        home = await vehicle_home(link)
        items = await link.request("mission download", link.mission_raw.download_mission)
        system_id, url = link.system_id, link.url
    if not items:
        raise Refused(f"vehicle {system_id} has no mission")
    fields = [mf.ItemFields.from_message(i) for i in items]  # MAVSDK's mission_raw MissionItem has the same 13 fields
    try:
        plan = mf.from_mission_items(fields, home, frame=args.frame)
    except mf.MissionValueError as exc:
        raise UavmError(f"the mission of vehicle {system_id} cannot be written as a mission file: {exc}") from None
    text = mf.dump_mission(plan, header=f"Downloaded by uavm-gcs from vehicle {system_id} at {url} ({len(fields)} items).")
    if args.file == "-":
        sys.stdout.write(text)
    else:
        write_file(Path(args.file), text)
        print(f"wrote {len(fields)} items of vehicle {system_id}'s mission to {args.file}")
    return 0


# --- run ------------------------------------------------------------------------------------------
class _Progress:
    """The run's display: a rich progress bar on a terminal, else one line per event (both on stdout)."""

    def __init__(self, name: str, total: int, enabled: bool, rich: bool) -> None:
        self.enabled = enabled
        self._bar: Any = None
        self._task: Any = None
        if enabled and rich:
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                TextColumn,
            )

            self._bar = Progress(TextColumn(f"[bold]{name}[/bold]"), BarColumn(), MofNCompleteColumn(),
                                 TextColumn("{task.description}"), transient=False)  # fmt: skip
            self._task = self._bar.add_task("", total=total)
            self._bar.start()

    def line(self, text: str) -> None:
        if not self.enabled:
            return
        if self._bar is not None:
            self._bar.console.print(text)
        else:
            print(text, flush=True)

    def update(self, reached: int, description: str) -> None:
        if self._bar is not None:
            self._bar.update(self._task, completed=reached, description=description)

    def stop(self) -> None:
        if self._bar is not None:
            self._bar.stop()


class _Run:
    """One mission run: the follower fed from the vehicle's streams, and what the display needs."""

    def __init__(self, link: Link, plan: mf.MissionPlan, disarms: bool, progress: _Progress) -> None:
        self.link = link
        self.plan = plan
        self.follower = MissionFollower(len(plan.items), ends_on_ground(plan), disarms)
        self.progress = progress
        self.force_n = 0.0
        self.max_force_n = 0.0
        self.contact = False
        self.t_start = math.nan
        self._texts_seen = 0
        self._reported: set[int] = set()

    def start(self, mark: int, clock: SimClock) -> None:
        link, tel, f = self.link, self.link.telemetry, self.follower
        self._texts_seen, self.clock, self.t_start = mark, clock, clock.now_s
        link.background(self._feed(link.messages("MISSION_CURRENT"), lambda m: f.on_current(int(m["seq"]), int(m.get("mission_state", 0)))))
        link.background(self._feed(link.messages("MISSION_ITEM_REACHED"), lambda m: self._reached(int(m["seq"]))))
        link.background(self._feed(link.messages("UAVM_EE_STATE"), self._ee))
        link.background(self._feed(tel.subscribe_flight_mode(), lambda v: f.on_mode(v.name)))
        link.background(self._feed(tel.subscribe_armed(), lambda v: f.on_armed(bool(v))))
        link.background(self._feed(tel.subscribe_landed_state(), lambda v: f.on_landed(v.name)))

    async def _feed(self, stream: Any, handle: Any) -> None:
        async for value in stream:
            handle(value)

    def _ee(self, state: dict[str, Any]) -> None:
        self.contact = bool(state["contact"])
        self.force_n = math.hypot(state["force_x"], state["force_y"], state["force_z"])
        self.max_force_n = max(self.max_force_n, self.force_n)

    def _reached(self, seq: int) -> None:
        self.follower.on_reached(seq)
        if seq not in self._reported and 0 <= seq < len(self.plan.items):
            self._reported.add(seq)
            self.progress.line(f"t = {self.clock.now_s:8.3f} s  item {seq} reached: {item_label(self.plan.items[seq])}"
                               f"  ({len(self.follower.reached)}/{len(self.plan.items)})")  # fmt: skip

    @property
    def elapsed(self) -> float:
        return self.clock.now_s - self.t_start

    def check(self) -> bool:
        """Process new STATUSTEXTs, refresh the display; True when the mission is over (finished or failed)."""
        for text in self.link.texts.since(self._texts_seen):
            self.follower.on_text(text.severity, text.text)
            self.progress.line(f"t = {self.clock.now_s:8.3f} s  vehicle {text.level}: {text.text}")
        self._texts_seen = self.link.texts.mark()
        f = self.follower
        seq = min(max(f.current, 0), len(self.plan.items) - 1)
        contact = f", contact {self.force_n:.1f} N" if self.contact else ""
        self.progress.update(len(f.reached), f"item {seq}: {item_label(self.plan.items[seq])}, t = {self.clock.now_s:.1f} s{contact}")
        return f.finished or f.failure is not None

    def summary(self) -> dict[str, Any]:
        f = self.follower
        return {"system_id": self.link.system_id, "finished": f.finished, "failure": f.failure, "items": len(self.plan.items),
                "reached": sorted(f.reached), "t_start": self.t_start, "duration_s": self.elapsed, "landed_state": f.landed,
                "armed": f.armed, "max_contact_force_n": self.max_force_n, "warnings": list(f.warnings)}  # fmt: skip


async def _arm_if_grounded(link: Link, clock: SimClock) -> bool:
    """Arm a vehicle that is disarmed on the ground (a mission needs it armed); True if it armed it."""
    armed = link.watch(link.telemetry.subscribe_armed())
    landed = link.watch(link.telemetry.subscribe_landed_state())
    await clock.until(lambda: armed.count > 0 and landed.count > 0, CONFIRM_S, lambda: "mission run: no HEARTBEAT/EXTENDED_SYS_STATE from the vehicle")
    if armed.latest:
        return False
    await link.request("arm", link.action.arm)
    t_armed = clock.now_s
    await clock.until(lambda: armed.latest is True and armed.sim_s > t_armed, CONFIRM_S,
                      lambda: f"arm accepted, but vehicle {link.system_id} did not report armed within {CONFIRM_S:g} s")  # fmt: skip
    return True


async def run_mission(args: argparse.Namespace) -> int:
    plan = mf.load_mission(args.file)  # before anything is sent (exit 2 with file:line)
    name = _name(plan, args.file)
    budget = args.sim_timeout if args.sim_timeout is not None else mission_budget_s(plan)
    async with Link(args.connect, args.timeout) as link:
        await link.dialect()
        clock = await link.clock()
        await prepare_and_upload(link, plan, args.file)
        disarms = float(await link.request("reading COM_DISARM_LAND", lambda: link.param.get_param_float("COM_DISARM_LAND"))) >= 0
        progress = _Progress(name, len(plan.items), enabled=not args.json, rich=sys.stdout.isatty())
        progress.line(f"mission {name}: {len(plan.items)} items uploaded to vehicle {link.system_id} at t = {clock.now_s:.3f} s;"
                      f" timeout {budget:g} s of simulation time")  # fmt: skip
        try:
            if await _arm_if_grounded(link, clock):
                progress.line(f"vehicle {link.system_id} armed (it was disarmed on the ground)")
            run = _Run(link, plan, disarms, progress)
            mark = link.texts.mark()
            await link.request("mission start", link.mission_raw.start_mission)
            run.start(mark, clock)
            try:
                await clock.until(run.check, budget, lambda: _timeout_message(run, name, budget))
            finally:
                run.check()
        finally:
            progress.stop()
        result = run.summary()
    f = run.follower
    if f.failure is not None:
        raise VehicleFailed(f"mission {name}: {f.failure} (t = {result['duration_s']:.2f} s after the start)")
    if args.json:
        print(json.dumps(result))
    else:
        end = f"; {f.landed.lower().replace('_', ' ')}, {'armed' if f.armed else 'disarmed'}" if f.ends_on_ground and f.landed else ""
        contact = f"; max contact force {run.max_force_n:.1f} N" if run.max_force_n > 0 else ""
        print(f"mission {name} finished: {len(f.reached)}/{len(plan.items)} items in {result['duration_s']:.2f} s of"
              f" simulation time{end}{contact}")  # fmt: skip
        for warning in f.warnings:
            print(f"uavm-gcs: warning: {warning}", file=sys.stderr)
    return 0


def _timeout_message(run: _Run, name: str, budget: float) -> str:
    f = run.follower
    seq = min(max(f.current, 0), len(run.plan.items) - 1)
    return (f"mission {name}: not finished after {budget:g} s of simulation time: at item {seq} of {len(run.plan.items)}"
            f" ({item_label(run.plan.items[seq])}), {len(f.reached)} reached")  # fmt: skip
