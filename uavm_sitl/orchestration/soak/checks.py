"""The soak's checks: each judges what the meters and the processes left and fills the report.

Interface: :func:`check_exceptions`, :func:`check_zenoh`, :func:`check_mavlink`, :func:`check_memory`; each
sets its verdict in ``SoakReport.checks`` and appends to ``.problems``. They read the files of the output
folder ``out`` (mission logs, ``flight.tlog``); :func:`check_memory` writes ``rss.csv``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from uavm_sitl.orchestration.soak.config import EVENT_EXTRAS
from uavm_sitl.orchestration.soak.memory import rss_growth
from uavm_sitl.orchestration.soak.meters import MavlinkMeter, ZenohMeter, tlog_seq
from uavm_sitl.orchestration.soak.outputs import error_lines, recorder_summary
from uavm_sitl.orchestration.soak.rates import RateTracker, expected_rates, rate_result
from uavm_sitl.orchestration.soak.report import SoakReport


def check_exceptions(r: SoakReport, out: Path, loops: Sequence[dict[str, Any]], mission_outputs: Sequence[Path],
                     vehicle_err: str, recorder_log: Path, alive: Mapping[str, bool],
                     exits: Mapping[str, tuple[bool, int]]) -> None:  # fmt: skip
    """``exceptions``: no error in any output, every process alive to the end with exit 0, no failed loop or loss."""
    ok = True
    outputs = {"vehicle": vehicle_err, "recorder": recorder_log.read_text()}
    for path in mission_outputs:
        outputs[f"mission {path.stem}"] = path.read_text()
    for name, text in outputs.items():
        for line in error_lines(text):
            ok = False
            r.problems.append(f"{name}: {line}")
    for name, (alive_at_end, code) in exits.items():
        r.processes[name] = {"alive_at_end": alive_at_end and alive.get(name, True), "exit": code}
        if not (alive_at_end and alive.get(name, True)) or code != 0:
            ok = False
            r.problems.append(f"{name}: alive at the end {alive_at_end}, exit code {code}")
    failed = [loop for loop in loops if loop.get("exit") != 0]
    r.missions = {"loops": len(loops), "failed": len(failed), "failed_loops": failed[:10]}
    for loop in failed[:5]:
        tail = (out / "missions" / f"loop-{loop['index']:04d}.log").read_text().strip().splitlines()[-3:]
        r.problems.append(f"mission loop {loop['index']} exited {loop.get('exit')}: {' | '.join(tail)}")
    r.recorder = recorder_summary(outputs["recorder"])
    losses = r.recorder.get("link_losses", 0)
    if losses:  # the vehicle never stops sending: a loss is the recorder's (or the link's) fault
        r.problems.append(f"recorder: reported the vehicle lost {losses} times")
    r.checks["exceptions"] = ok and not failed and bool(loops) and not losses


def check_zenoh(r: SoakReport, zenoh: ZenohMeter) -> None:
    """``zenoh``: every key contiguous and consistent, all ending at one step, nothing undecodable or dropped."""
    r.zenoh = zenoh.snapshot()
    keys_ok = all(k["ok"] for k in r.zenoh["keys"].values())
    dropped = r.recorder.get("zenoh_dropped")
    r.zenoh["recorder_dropped"] = dropped
    ok = keys_ok and r.zenoh["same_last_step"] and not r.zenoh["undecodable"] and dropped in (0, None)
    if not ok:
        r.problems.append(f"zenoh: keys ok {keys_ok}, same last step {r.zenoh['same_last_step']}, "
                          f"undecodable {len(r.zenoh['undecodable'])}, recorder dropped {dropped}")  # fmt: skip
    r.checks["zenoh"] = ok


def check_mavlink(r: SoakReport, meter: MavlinkMeter, requested: Mapping[int, float], window_s: float,
                  out: Path) -> None:  # fmt: skip
    """``mavlink_rates`` (every stream of the GCS link) and ``mavlink_seq`` (the GCS link, the API link's tlog)."""
    from uavm_sitl.contracts.stream_rates import intervals_us_by_id

    expected = expected_rates(intervals_us_by_id(meter.mavutil.mavlink), requested)
    streams: dict[str, dict[str, Any]] = {}
    ok = True
    for msg_id, hz in sorted(expected.items(), key=lambda item: -item[1]):
        tracker = meter.streams.get(msg_id, RateTracker(window_s))
        event_id = EVENT_EXTRAS.get(meter.name_of(msg_id))
        events = None if event_id is None else meter.streams.get(meter.id_of(event_id))
        result = rate_result(tracker, hz, events=events)
        streams[meter.name_of(msg_id)] = result.to_dict()
        if not result.ok:
            ok = False
            r.problems.append(f"mavlink: {meter.name_of(msg_id)} at {result.rate_hz:.3f} Hz, requested {hz:g} Hz"
                              f" ({result.windows_failed} of {result.windows_checked} windows off)")
    r.mavlink["streams"] = streams
    r.mavlink["rcvbuf_bytes"] = meter.rcvbuf_bytes
    r.mavlink["seq"] = {"received": meter.seq.received, "dropped": meter.seq.dropped,
                        "out_of_order": meter.seq.out_of_order, "gaps": meter.seq.gaps}  # fmt: skip
    r.checks["mavlink_rates"] = ok
    api = tlog_seq(out / "flight.tlog", meter.sysid)
    r.mavlink["api_seq_recorder"] = {"received": api.received, "dropped": api.dropped,
                                     "out_of_order": api.out_of_order, "gaps": api.gaps}  # fmt: skip
    r.checks["mavlink_seq"] = meter.seq.contiguous and api.contiguous
    if not meter.seq.contiguous:
        r.problems.append(f"mavlink: {meter.seq.dropped} messages dropped on the GCS link (seq gaps {meter.seq.gaps})")
    if not api.contiguous:
        r.problems.append(f"mavlink: {api.dropped} messages dropped on the API link as the recorder's tlog has it"
                          f" ({api.out_of_order} out of order; seq gaps {api.gaps})")


def check_memory(r: SoakReport, out: Path, rss: Mapping[str, Sequence[tuple[float, float]]]) -> None:
    """``memory``: the vehicle's and the recorder's VmRSS growth after the warm-up; writes ``out/rss.csv``."""
    ok = True
    with (out / "rss.csv").open("w") as csv:  # the raw samples, to recompute or plot
        csv.write("process,sim_s,vmrss_kib\n")
        for name, samples in rss.items():
            csv.writelines(f"{name},{t:.3f},{kib:.0f}\n" for t, kib in samples)
    for name, samples in rss.items():
        try:
            result = rss_growth(samples)
        except ValueError as exc:
            r.memory[name] = {"error": str(exc)}
            ok = ok if name == "soak" else False
            continue
        r.memory[name] = result.to_dict()
        if name != "soak" and not result.ok:  # the soak's own meters are reported, not judged
            ok = False
            r.problems.append(f"memory: {name} grew {result.growth * 100:.2f} % after the warm-up")
    r.checks["memory"] = ok
