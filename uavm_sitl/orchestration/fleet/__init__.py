"""Several vehicles at once: ``uavm-sitl fleet N``, and the fuzz campaign and the soak sharded over Ray.

One concept per module:

- :mod:`.layout`  PX4's multi-instance layout for N vehicles (ports, system ids, Zenoh endpoints), the table
- :mod:`.run`     ``uavm-sitl fleet``: start the router and the vehicles, print the table, watch, stop
- :mod:`.shards`  a run split by seed over Ray tasks: the plan, the Ray cluster, the failing shards
- :mod:`.soak_shards`  ``uavm-sitl soak --shards K``: the soak's shards and their merged verdict

:func:`register` adds ``fleet`` to ``uavm-sitl``; :func:`add_shard_options` adds
``--shards K --address ADDR --temp-dir DIR`` to a command (``soak``). Ray is imported only
when ``--shards`` is given (extra ``campaign``).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from uavm_sitl.orchestration.fleet.layout import DEFAULT_GCS_PORT


def register(subparsers: Any) -> None:
    """Add ``fleet`` to ``uavm-sitl``."""
    p = subparsers.add_parser("fleet", help="N vehicles on PX4's multi-instance ports, optionally behind one Zenoh router",
                              description="Start N firmware-sim processes as PX4 instances B..B+N-1 (system ids B+1.., "
                              "ports offset by instance), print where to connect to each, and stop them all on Ctrl-C "
                              "or SIGTERM; if one exits, the fleet says which and stops (exit 1).")  # fmt: skip
    p.add_argument("count", type=int, metavar="N", help="number of vehicles")
    p.add_argument("--env", default="none", help="every vehicle's environment: none, wall, springs (default none)")
    p.add_argument("--speed", default="1", help="simulation speed: a factor of real time or 'max' (default 1)")
    p.add_argument("--start", default="hover", help="hover or ground (default hover)")
    p.add_argument("--base-instance", type=int, default=0, metavar="B",
                   help="instance of the first vehicle; every port is offset by it (default 0: system ids 1..N)")
    p.add_argument("--gcs-port", type=int, default=DEFAULT_GCS_PORT, metavar="PORT",
                   help=f"where every vehicle's GCS link sends (default {DEFAULT_GCS_PORT}, as PX4)")
    p.add_argument("--router", nargs="?", const="tcp/127.0.0.1:7447", default=None, metavar="ENDPOINT",
                   help="run one Zenoh router on ENDPOINT (default tcp/127.0.0.1:7447) and make every vehicle its "
                   "client: one subscriber there sees every system id")  # fmt: skip
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="a parameter of every vehicle")
    p.add_argument("--out", type=Path, default=None, metavar="DIR", help="folder of the logs (default ./runs/fleet-...)")
    p.add_argument("--json", action="store_true", help="print the endpoints as one JSON line instead of the table")
    p.set_defaults(run=_run)


def _run(args: argparse.Namespace) -> int:
    from uavm_sitl.orchestration.fleet.run import FleetOptions, run_fleet

    return run_fleet(FleetOptions(count=args.count, env=args.env, speed=args.speed, start=args.start,
                                  base_instance=args.base_instance, gcs_port=args.gcs_port, router=args.router,
                                  sets=tuple(args.set), out=args.out, json=args.json))  # fmt: skip


def add_shard_options(parser: argparse.ArgumentParser) -> None:
    """``--shards K [--address ADDR] [--temp-dir DIR]``: the run split by seed over K Ray tasks."""
    parser.add_argument("--shards", type=int, default=None, metavar="K",
                        help="split the run by seed over K Ray tasks, each its own vehicle on free ports "
                        "(needs pip install 'uavm-sitl[campaign]')")  # fmt: skip
    parser.add_argument("--address", default=None, metavar="ADDR",
                        help="with --shards: a running Ray cluster (default: a local one for this run)")
    parser.add_argument("--temp-dir", type=Path, default=None, metavar="DIR",
                        help="with --shards and no --address: the local Ray cluster's temporary folder")


def shard_request(args: argparse.Namespace) -> bool:
    """True when the command was given ``--shards``; UavmError for --address or --temp-dir without it."""
    from uavm_sitl.contracts.errors import UavmError

    if args.shards is None and (args.address is not None or args.temp_dir is not None):
        raise UavmError("--address and --temp-dir go with --shards K")
    return args.shards is not None
