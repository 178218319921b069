"""``record``'s command line, validated: :class:`RecordOptions`.

Interface
---------
- :func:`options_from_args` ``(args, dialect) -> RecordOptions``; UavmError (exit 2) for a bad option.
- :func:`output_paths` ``(out, force) -> (mcap, tlog)``: the tlog beside the ``.mcap``; refuses
  other suffixes, directories and (without ``force``) existing files.
- :func:`parse_rates` ``(items, dialect) -> {message id: Hz}`` for ``--rate MSG=HZ``.
- :data:`DEFAULT_FLUSH_S`, :data:`DEFAULT_EXIT_SILENCE_S`.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from gcs.endpoints import parse_connect
from uavm_sitl.contracts.errors import UavmError

DEFAULT_FLUSH_S = 1.0
DEFAULT_EXIT_SILENCE_S = 2.0


@dataclass(frozen=True)
class RecordOptions:
    """``record``'s command line, validated."""

    mcap: Path
    tlog: Path
    connect: str
    pymavlink_url: str
    timeout_s: float
    zenoh: str | None = None
    zenoh_credentials: Any = field(default=None, repr=False)  # --zenoh-auth (zenoh_security.Credentials)
    duration_s: float | None = None
    until_disarmed: bool = False
    until_exit_s: float | None = None
    rates: dict[int, float] = field(default_factory=dict)  # message id -> Hz
    flush_s: float = DEFAULT_FLUSH_S
    json: bool = False
    sends_first: bool = False  # udpout://, tcpout://: a keepalive heartbeat tells the vehicle where to send


def output_paths(out: Path, force: bool) -> tuple[Path, Path]:
    """(mcap, tlog) for ``--out``; UavmError if the name is not .mcap or a file exists (without ``force``)."""
    if out.suffix.lower() != ".mcap":
        raise UavmError(f"--out {out}: the recording is an MCAP file, give it the suffix .mcap (the .tlog goes beside it)")
    tlog = out.with_suffix(".tlog")
    for path in (out, tlog):
        if path.is_dir():
            raise UavmError(f"--out: {path} is a directory")
        if path.exists() and not force:
            raise UavmError(f"{path} exists; use --force to overwrite it")
    return out, tlog


def parse_rates(items: list[str], dialect: Any) -> dict[int, float]:
    """``MSG=HZ`` items as {message id: Hz}; UavmError for an unknown message or a rate that is not > 0."""
    rates: dict[int, float] = {}
    for item in items:
        name, sep, value = item.partition("=")
        msg_id = getattr(dialect, f"MAVLINK_MSG_ID_{name.strip().upper()}", None) if sep else None
        if msg_id is None:
            raise UavmError(f"--rate {item!r}: expected MSG=HZ with a MAVLink message name, e.g. ATTITUDE=100")
        try:
            hz = float(value)
        except ValueError:
            hz = math.nan
        if not (math.isfinite(hz) and hz > 0):
            raise UavmError(f"--rate {item!r}: the rate must be a number of Hz > 0")
        rates[int(msg_id)] = hz
    return rates


def options_from_args(args: argparse.Namespace, dialect: Any) -> RecordOptions:
    endpoint = parse_connect(args.connect)
    for name, value in (("--duration", args.duration), ("--until-exit", args.until_exit), ("--flush", args.flush)):
        if value is not None and not (math.isfinite(value) and value > 0):
            raise UavmError(f"{name} must be a positive number of seconds, got {value:g}")
    mcap, tlog = output_paths(args.out, args.force)
    return RecordOptions(
        mcap=mcap,
        tlog=tlog,
        connect=endpoint.mavsdk_url,
        pymavlink_url=endpoint.pymavlink_url,
        sends_first=endpoint.sends_first,
        timeout_s=args.timeout,
        zenoh=args.zenoh,
        zenoh_credentials=getattr(args, "zenoh_auth", None),
        duration_s=args.duration,
        until_disarmed=args.until_disarmed,
        until_exit_s=args.until_exit,
        rates=parse_rates(args.rate, dialect),
        flush_s=args.flush,
        json=args.json,
    )
