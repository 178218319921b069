"""``uavm-gcs``: the ground client of UAV-M SITL, on the command line.

Every command takes the common options (:func:`common_options`): ``--connect URL``
(default the API link of instance 0, ``udpin://0.0.0.0:14540``; :mod:`gcs.endpoints`),
``--timeout S`` (wall seconds to find the vehicle), ``--zenoh``, ``--zenoh-auth``,
``--signing-key``, before or after the command's name (:data:`COMMON_HELP`); and, where its
output is data, ``--json``. Each command lives in its own module, which adds its sub-parser in
``register(subparsers, common)`` (``common``: the parent parser of the common options, without
defaults) and runs as ``args.run(args) -> exit code``:

- :mod:`gcs.commands` -- status, arm, disarm, takeoff, land, hold, rtl, goto, ee, params, mission
- :mod:`gcs.monitor` -- monitor (live terminal view of MAVLink and Zenoh)
- :mod:`gcs.record` -- record (tlog + MCAP); ``report`` points to ``uavm-sitl report``
- :mod:`gcs.recover` -- recover (an indexed MCAP from a recording cut short by ``kill -9``)
- :mod:`gcs.view.command` -- view (the vehicle in 3D in the Rerun viewer, live or from an ``.rrd``)

Exit codes: 0 done; 1 the vehicle failed what it was asked (a mission that did
not finish, a set-point not reached in time); 2 a usage error, no vehicle within
the timeout, a refused command (with the vehicle's reason) or a rejected mission
file (with its line), always one line on stderr and no stack trace; 130 Ctrl-C.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import NoReturn

from gcs.endpoints import DEFAULT_CONNECT
from gcs.errors import VehicleFailed
from uavm_sitl.contracts.errors import UavmError
from uavm_sitl.contracts.stop_signals import make_stop_signals_deliverable
from uavm_sitl.transport.zenoh_security import credentials_argument  # --zenoh-auth

EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130
DEFAULT_TIMEOUT_S = 10.0
COMMAND_MODULES = ("gcs.commands", "gcs.monitor", "gcs.record", "gcs.recover", "gcs.view.rrd_command", "gcs.view.command")


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (exit 2)."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message}\n")


COMMON_HELP = (
    "These options go before or after COMMAND (and ACTION); given more than once, the last one wins,"
    " so a value after COMMAND wins over one before it."
)


def common_options(*, defaults: bool = True) -> argparse.ArgumentParser:
    """The options every command takes (a parent parser).

    ``uavm-gcs`` itself takes them with their defaults; every command's sub-parser takes them with
    ``defaults=False`` (argparse.SUPPRESS): there an option sets its value only when given, and the
    sub-parser's values are copied over the top-level ones, so the last one given wins.
    """
    parent = argparse.ArgumentParser(add_help=False)
    common = parent.add_argument_group("common options", COMMON_HELP)
    common.add_argument("--connect", default=DEFAULT_CONNECT, metavar="URL",
                        help=f"vehicle connection (default {DEFAULT_CONNECT}, the API link of instance 0)")
    common.add_argument("--timeout", type=float, default=DEFAULT_TIMEOUT_S, metavar="S",
                        help=f"wall seconds to wait for the vehicle (default {DEFAULT_TIMEOUT_S:g})")
    common.add_argument("--zenoh", metavar="ENDPOINT",
                        help="the vehicle's Zenoh endpoint (default tcp/127.0.0.1:7447+sysid-1)")  # fmt: skip
    # --- zenoh access control (uavm_sitl.transport.zenoh_security) ---
    common.add_argument("--zenoh-auth", type=credentials_argument, metavar="FILE",
                        help="Zenoh credentials (YAML: user, password) for a vehicle started with --zenoh-auth")  # fmt: skip
    # --- end zenoh access control ---
    # --- signing (gcs.signing_relay) ---
    common.add_argument("--signing-key", type=Path, metavar="FILE",
                        help="sign every MAVLink frame sent (MAVLink 2 signing) with the key in FILE (64 hex digits or"
                             " a passphrase, as firmware-sim --signing-key) and accept only frames signed with it")  # fmt: skip
    # --- end signing ---
    if not defaults:
        for action in parent._actions:
            action.default = argparse.SUPPRESS
    return parent


def build_parser() -> argparse.ArgumentParser:
    description = "Ground client of UAV-M SITL: commands, missions, monitor, recording."
    parser = _Parser(prog="uavm-gcs", description=description, parents=[common_options()])
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser, metavar="COMMAND")
    common = common_options(defaults=False)
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub, common)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``uavm-gcs``."""
    make_stop_signals_deliverable()
    args = build_parser().parse_args(argv)
    if not args.timeout > 0:
        print("uavm-gcs: error: --timeout must be > 0", file=sys.stderr)
        return EXIT_USAGE
    from gcs import signing_relay

    try:
        with signing_relay.around(args):  # --signing-key: the command talks through a signing relay
            return int(args.run(args))
    except VehicleFailed as exc:
        print(f"uavm-gcs: failed: {exc}", file=sys.stderr)
        return EXIT_FAILED
    except UavmError as exc:
        print(f"uavm-gcs: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("uavm-gcs: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
