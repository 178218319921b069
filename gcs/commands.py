"""The everyday ``uavm-gcs`` commands: status, arm, disarm, takeoff, land, hold, rtl, goto, ee, params, mission.

:func:`register` adds their sub-parsers (each with ``--help`` and the common options of
:func:`gcs.cli.common_options`); each runs as ``args.run(args) -> exit code``, one
``asyncio.run`` around one MAVSDK session (:class:`gcs.link.Link`, destroyed on exit and
on Ctrl-C). The modules that do the work are imported when a command runs, so ``--help``
and argument errors never load MAVSDK:

- :mod:`gcs.commands_status` -- status
- :mod:`gcs.commands_flight` -- arm, disarm, takeoff, land, hold, rtl, goto, ee
- :mod:`gcs.commands_params` -- params list | get | set | save | load
- :mod:`gcs.commands_mission` -- mission upload | download | run
- :mod:`gcs.commands_logic`, :mod:`gcs.commands_view` -- the I/O-free parts

Units on the command line: metres, seconds of *simulation* time (``--sim-timeout``),
degrees for every angle. UAV positions are relative to home (``--frame enu``: x east,
y north, z up, the default; ``ned``: x north, y east, z down); end-effector poses are in
the fuselage frame {f} (FLU: x forward, y left, z up).
"""

from __future__ import annotations

import argparse
import asyncio
import importlib
import math
from collections.abc import Callable, Coroutine
from typing import Any

DEFAULT_SIM_TIMEOUT_S = 60.0
Runner = Callable[[argparse.Namespace], int]


def _runner(module: str, function: str) -> Runner:
    """``args -> exit code``: ``asyncio.run(module.function(args))``, the module imported on use."""

    def run(args: argparse.Namespace) -> int:
        coroutine: Callable[[argparse.Namespace], Coroutine[Any, Any, int]] = getattr(importlib.import_module(module), function)
        return asyncio.run(coroutine(args))

    run.__name__ = function
    return run


def _float(text: str) -> float:
    """A finite number (argparse type)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return value


def _positive(text: str) -> float:
    value = _float(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"{text!r} must be > 0")
    return value


def _wait_options(p: argparse.ArgumentParser, what: str, *, tolerance: float | None = None, unit: str = "m") -> None:
    p.add_argument("--no-wait", action="store_true", help=f"return once the vehicle accepted the command (do not wait {what})")
    p.add_argument("--sim-timeout", type=_positive, default=DEFAULT_SIM_TIMEOUT_S, metavar="S",
                   help=f"seconds of SIMULATION time to wait {what} (default {DEFAULT_SIM_TIMEOUT_S:g}); exit 1 after")  # fmt: skip
    if tolerance is not None:
        p.add_argument("--tolerance", type=_positive, default=tolerance, metavar=unit.upper(),
                       help=f"done within this distance ({unit}, default {tolerance:g})")  # fmt: skip


def register(subparsers: Any, common: argparse.ArgumentParser) -> None:
    """Add the commands of this module to ``uavm-gcs``'s sub-parsers."""
    add = subparsers.add_parser
    flight = "gcs.commands_flight"

    p = add("status", parents=[common], help="one screen of the vehicle's state, then exit",
            description="Mode, armed, landed state, UAV position (ENU and NED from home) and attitude, end-effector pose"
                        " x_e in {f}, contact, passivity observers/controllers (Zenoh), battery and health.")  # fmt: skip
    p.add_argument("--json", action="store_true", help="print JSON")
    p.add_argument("--plain", action="store_true", help="plain text even on a terminal")
    p.set_defaults(run=_runner("gcs.commands_status", "run_status"))

    p = add("arm", parents=[common], help="arm the vehicle", description="Arm (COMPONENT_ARM_DISARM) and wait for the armed heartbeat.")
    p.set_defaults(run=_runner(flight, "run_arm"))
    p = add("disarm", parents=[common], help="disarm the vehicle (on the ground)",
            description="Disarm; the vehicle refuses in the air (exit 2 with its reason).")  # fmt: skip
    p.set_defaults(run=_runner(flight, "run_disarm"))

    p = add("takeoff", parents=[common], help="take off and hover",
            description="Set MIS_TAKEOFF_ALT (with --alt), take off (NAV_TAKEOFF) and wait until hovering at the altitude.")  # fmt: skip
    p.add_argument("--alt", type=_float, metavar="M", help="altitude above home (m; default: the vehicle's MIS_TAKEOFF_ALT)")
    _wait_options(p, "until hovering at the altitude", tolerance=0.3)
    p.set_defaults(run=_runner(flight, "run_takeoff"))

    p = add("land", parents=[common], help="land where the vehicle is",
            description="Land (NAV_LAND) and wait until on the ground and disarmed (COM_DISARM_LAND).")  # fmt: skip
    _wait_options(p, "until landed and disarmed")
    p.set_defaults(run=_runner(flight, "run_land"))

    p = add("hold", parents=[common], help="hold position (AUTO.LOITER)", description="Switch to AUTO.LOITER where the vehicle is.")
    p.set_defaults(run=_runner(flight, "run_hold"))

    p = add("rtl", parents=[common], help="return to launch and land",
            description="Return (climb to RTL_RETURN_ALT, fly home, land) and wait until on the ground and disarmed.")  # fmt: skip
    _wait_options(p, "until landed at home and disarmed")
    p.set_defaults(run=_runner(flight, "run_rtl"))

    p = add("goto", parents=[common], help="fly the UAV to a position relative to home",
            description="UAV position set-point (DO_REPOSITION) in metres relative to home; waits until within"
                        " --tolerance and stopped there, and reports the error left. Frames: enu (x east, y north, z up)"
                        " or ned (x north, y east, z down).")  # fmt: skip
    for axis in ("x", "y", "z"):
        p.add_argument(axis, type=_float, metavar=axis.upper(), help=f"{axis} (m from home, in --frame)")
    p.add_argument("--yaw", type=_float, metavar="DEG",
                   help="heading (deg; enu: 0 east, counter-clockwise; ned: 0 north, clockwise; default: keep)")  # fmt: skip
    p.add_argument("--frame", choices=("enu", "ned"), default="enu", help="frame of X Y Z and --yaw (default enu)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    _wait_options(p, "until within the tolerance and stopped", tolerance=0.3)
    p.set_defaults(run=_runner(flight, "run_goto"))

    p = add("ee", parents=[common], help="end-effector pose set-point in the fuselage frame {f}",
            description="End-effector pose set-point x_e^des (UAVM_EE_SETPOINT) in the fuselage frame {f}, FLU (x"
                        " forward, y left, z up; metres from the UAV's centre of mass) with the orientation as roll,"
                        " pitch, yaw in DEGREES (fR_e = Rz(yaw) Ry(pitch) Rx(roll); default 0 0 0). Waits until the"
                        " end-effector is within tolerance or, in contact (a set-point inside a wall is never"
                        " reached), until it stops moving; reports the error left and the contact force.")  # fmt: skip
    for axis, name in (("x", "forward"), ("y", "left"), ("z", "up")):
        p.add_argument(axis, type=_float, metavar=axis.upper(), help=f"{axis} in {{f}} (m, {name})")
    p.add_argument("rpy", type=_float, nargs="*", metavar="DEG",
                   help="ROLL PITCH YAW of the orientation in {f} (deg; all three or none)")  # fmt: skip
    p.add_argument("--angle-tolerance", type=_positive, default=1.0, metavar="DEG", help="orientation tolerance (deg, default 1)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    _wait_options(p, "until reached or at rest", tolerance=0.01)
    p.set_defaults(run=_runner(flight, "run_ee"))

    _register_params(add, common)
    _register_mission(add, common)


def _register_params(add: Any, common: argparse.ArgumentParser) -> None:
    params = "gcs.commands_params"
    top = add("params", parents=[common], help="parameters over the parameter protocol (list, get, set, save, load)",
              description="The vehicle's parameters with units, bounds and docs from the registry (uavm_sitl/contracts/params.py).")  # fmt: skip
    sub = top.add_subparsers(dest="params_command", required=True, metavar="ACTION")
    p = sub.add_parser("list", parents=[common], help="every parameter (or those matching --filter)")
    p.add_argument("--filter", metavar="GLOB", help="names matching this glob, case-insensitive (e.g. 'EE_*')")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(run=_runner(params, "run_list"))
    p = sub.add_parser("get", parents=[common], help="one parameter")
    p.add_argument("name", metavar="NAME")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(run=_runner(params, "run_get"))
    p = sub.add_parser("set", parents=[common], help="set one parameter (validated first, read back after)",
                       description="Validate NAME and VALUE against the registry (nothing is sent if they are wrong),"
                                   " set it, read it back.")  # fmt: skip
    p.add_argument("name", metavar="NAME")
    p.add_argument("value", metavar="VALUE")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(run=_runner(params, "run_set"))
    p = sub.add_parser("save", parents=[common], help="write every parameter to a YAML file (firmware-sim --params FILE)")
    p.add_argument("file", metavar="FILE", help="YAML file to write ('-': standard output)")
    p.set_defaults(run=_runner(params, "run_save"))
    p = sub.add_parser("load", parents=[common], help="set the parameters of a YAML file (those settable in flight)",
                       description="Validate the whole file first (nothing is sent if any line is wrong), then set the"
                                   " parameters that differ from the vehicle's. Parameters fixed at the vehicle's start"
                                   " ('start' in uavm-sitl params: SIM_DT, ENV_*, GEAR_*, ...) are skipped and reported, not an error: a file saved with"
                                   " 'params save' holds them too; start the vehicle with 'firmware-sim --params FILE' to"
                                   " apply them.")  # fmt: skip
    p.add_argument("file", metavar="FILE", help="YAML file NAME: value")
    p.set_defaults(run=_runner(params, "run_load"))


def _register_mission(add: Any, common: argparse.ArgumentParser) -> None:
    mission = "gcs.commands_mission"
    top = add("mission", parents=[common], help="mission files: upload, download, run (gcs/missions/README.md)",
              description="Mission files (YAML; gcs/missions/README.md) are validated completely before anything is sent.")  # fmt: skip
    sub = top.add_subparsers(dest="mission_command", required=True, metavar="ACTION")
    p = sub.add_parser("upload", parents=[common], help="validate and upload a mission file",
                       description="Validate FILE, check vehicle.requires, set vehicle.params, upload the items.")  # fmt: skip
    p.add_argument("file", metavar="FILE")
    p.set_defaults(run=_runner(mission, "run_upload"))
    p = sub.add_parser("download", parents=[common], help="write the vehicle's mission to a mission file")
    p.add_argument("file", metavar="FILE", help="mission file to write ('-': standard output)")
    p.add_argument("--frame", choices=("enu", "ned"), default="enu", help="frame of the UAV positions written (default enu)")
    p.set_defaults(run=_runner(mission, "run_download"))
    p = sub.add_parser("run", parents=[common], help="upload, start and follow a mission to its end",
                       description="Validate and upload FILE, arm if on the ground, start the mission and follow it"
                                   " with a progress bar. Exit 0 when it finished (and, if it ends with land or rtl,"
                                   " the vehicle is down and disarmed); 1 on a failsafe, the vehicle leaving"
                                   " AUTO.MISSION or disarming in the air, or --sim-timeout.")  # fmt: skip
    p.add_argument("file", metavar="FILE")
    p.add_argument("--sim-timeout", type=_positive, metavar="S",
                   help="seconds of SIMULATION time the mission may take (default: 60 s + its holds + its path at 0.5 m/s)")  # fmt: skip
    p.add_argument("--json", action="store_true", help="print the result as JSON (no progress bar)")
    p.set_defaults(run=_runner(mission, "run_mission"))
