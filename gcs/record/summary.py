"""The recording's summary as the one line printed at the end.

Interface
---------
- :func:`summary_line` ``(summary) -> str`` for the dict of :meth:`~gcs.record.recorder.Recorder.summary`.
"""

from __future__ import annotations

from typing import Any


def summary_line(summary: dict[str, Any]) -> str:
    """The one-line summary printed at the end."""
    zenoh = summary["zenoh"]
    if zenoh:
        keys = ", ".join(f"{topic} {z['samples']}" for topic, z in zenoh.items())
        first: dict[int, int] = {}  # run -> the earliest seq any key was joined at
        for z in zenoh.values():
            for j in z["joined"]:
                first[j["run"]] = min(j["seq"], first.get(j["run"], j["seq"]))
        joined = ", ".join(f"run {run} at seq {seq}" for run, seq in sorted(first.items()))
        skipped = summary.get("zenoh_join_skipped", 0)
        settling = f"; {skipped} skipped while zenoh settled the subscription" if skipped else ""
        zenoh_text = f"Zenoh samples {keys}, {summary['zenoh_dropped']} dropped (joined {joined}{settling})"
    else:
        zenoh_text = "no Zenoh samples"
    runs = summary["runs"]
    return (
        f"recorded {summary['sim_time_s']:.3f} s of simulation time ({runs} vehicle run{'s' if runs != 1 else ''}): "
        f"{summary['mavlink_messages']} MAVLink messages ({summary['mavlink_types']} types) -> {summary['tlog']}; "
        f"{zenoh_text} -> {summary['mcap']}"
    )
