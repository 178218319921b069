"""``uavm-gcs`` flight commands: arm, disarm, takeoff, land, hold, rtl, goto, ee (MAVSDK action and mavlink_direct).

Each ``run_*`` coroutine takes the parsed arguments (:mod:`gcs.commands`) and returns the
exit code; errors are :mod:`gcs.errors` (the CLI prints them on one line). A refused
command raises :class:`~gcs.errors.Refused` with the vehicle's STATUSTEXT reason (exit 2);
a wait that runs out of *simulation* time (``--sim-timeout``) raises
:class:`~gcs.errors.VehicleFailed` with the error left (exit 1). Every wait is in
simulation time (:class:`gcs.link.SimClock`); ``--no-wait`` returns once the vehicle
accepted the command.

- arm / disarm / hold: the command, then its confirmation in telemetry (HEARTBEAT, within
  :data:`CONFIRM_S` of simulation time).
- takeoff [--alt M]: MIS_TAKEOFF_ALT set first (``action.set_takeoff_altitude``, validated
  against the registry), NAV_TAKEOFF, then wait until airborne in AUTO.LOITER within
  ``--tolerance`` of the altitude.
- land: NAV_LAND, then wait until on the ground and (COM_DISARM_LAND >= 0) disarmed.
- rtl: NAV_RETURN_TO_LAUNCH, then wait until it has flown and is on the ground again (and disarmed, as land).
- goto X Y Z: DO_REPOSITION (``action.goto_location``, lat/lon/alt AMSL from the
  vehicle's HOME_POSITION), then wait until within ``--tolerance`` (3-D) of the target
  and stopped there (:meth:`~gcs.commands_logic.UavTarget.reached`).
- ee X Y Z [ROLL PITCH YAW]: UAVM_EE_SETPOINT over mavlink_direct. The message has no
  ACK: a refusal is the vehicle's STATUSTEXT warning about the end-effector within
  :data:`REFUSAL_WINDOW_S` of simulation time (and at least :data:`REFUSAL_WINDOW_WALL_S`
  of wall time); then wait until within tolerance, or until the end-effector is still
  (:class:`~gcs.commands_logic.Settle`) while in contact or short of a set-point the vehicle
  said is beyond reach: a set-point inside a wall is never reached, and that is success.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from typing import Any

from gcs.commands_logic import (
    EeTarget,
    Settle,
    UavTarget,
    checked_value,
    contact_force_n,
    ee_target,
    px4_label,
    uav_target,
)
from gcs.commands_view import vector
from gcs.errors import NoVehicle, Refused, VehicleFailed
from gcs.link import WARNING_LEVEL, Link, SimClock
from uavm_sitl.contracts.errors import UavmError
from uavm_sitl.contracts.geodesy import Home
from uavm_sitl.contracts.rotations import wrap_180

#: Simulation seconds for a command's effect to show in telemetry (HEARTBEAT is 1 Hz of simulation time).
CONFIRM_S = 3.0
#: Simulation seconds after an end-effector set-point within which a refusal STATUSTEXT arrives.
REFUSAL_WINDOW_S = 0.5
REFUSAL_WINDOW_WALL_S = 0.2
#: Simulation seconds to wait for HOME_POSITION (streamed every 2 s of simulation time).
HOME_WAIT_S = 3.0


def _name(value: object) -> str | None:
    return None if value is None else str(getattr(value, "name", value))


def _link(args: argparse.Namespace) -> Link:
    return Link(args.connect, args.timeout)


def _emit(args: argparse.Namespace, text: str, data: dict[str, Any]) -> None:
    print(json.dumps(data) if getattr(args, "json", False) else text)


# --- arm, disarm, hold ---------------------------------------------------------------------------
async def run_arm(args: argparse.Namespace) -> int:
    return await _set_armed(args, True)


async def run_disarm(args: argparse.Namespace) -> int:
    return await _set_armed(args, False)


async def _set_armed(args: argparse.Namespace, want: bool) -> int:
    """Arm or disarm, then wait until the heartbeat reports it (the ACK alone does not change the armed bit)."""
    word = "armed" if want else "disarmed"
    async with _link(args) as link:
        clock = await link.clock()
        armed = link.watch(link.telemetry.subscribe_armed())
        await link.request("arm" if want else "disarm", link.action.arm if want else link.action.disarm)
        await clock.until(lambda: armed.latest is want, CONFIRM_S,
                          lambda: f"{'arm' if want else 'disarm'} accepted, but vehicle {link.system_id} did not report"
                                  f" {word} within {CONFIRM_S:g} s")  # fmt: skip
        print(f"vehicle {link.system_id}: {word} (t = {clock.now_s:.2f} s)")
    return 0


async def run_hold(args: argparse.Namespace) -> int:
    async with _link(args) as link:
        clock = await link.clock()
        mode = link.watch(link.telemetry.subscribe_flight_mode())
        t_sent = clock.now_s
        await link.request("hold", link.action.hold)
        await clock.until(lambda: _name(mode.latest) == "HOLD" and mode.sim_s > t_sent, CONFIRM_S,
                          lambda: f"hold accepted, but vehicle {link.system_id} did not report AUTO.LOITER within {CONFIRM_S:g} s")  # fmt: skip
        print(f"vehicle {link.system_id}: holding in AUTO.LOITER (t = {clock.now_s:.2f} s)")
    return 0


# --- takeoff, land, rtl ---------------------------------------------------------------------------
class _Flight:
    """The telemetry the flight waits read: mode, armed, landed state, position (all Watches)."""

    def __init__(self, link: Link) -> None:
        tel = link.telemetry
        self.mode = link.watch(tel.subscribe_flight_mode())
        self.armed = link.watch(tel.subscribe_armed())
        self.landed = link.watch(tel.subscribe_landed_state())
        self.position = link.watch(tel.subscribe_position())
        self.airborne_seen = False

    def landed_state(self) -> str | None:
        state = _name(self.landed.latest)
        if state not in (None, "ON_GROUND"):
            self.airborne_seen = True
        return state

    def relative_alt(self) -> float:
        p = self.position.latest
        return math.nan if p is None else float(p.relative_altitude_m)


async def run_takeoff(args: argparse.Namespace) -> int:
    if args.alt is not None:
        checked_value("MIS_TAKEOFF_ALT", args.alt)  # before anything is sent (exit 2)
    async with _link(args) as link:
        clock = await link.clock()
        flight = _Flight(link)
        if args.alt is not None:
            await link.request("takeoff (setting MIS_TAKEOFF_ALT)", lambda: link.action.set_takeoff_altitude(args.alt))
        alt = args.alt if args.alt is not None else await link.request("takeoff (reading MIS_TAKEOFF_ALT)", link.action.get_takeoff_altitude)
        t_sent = clock.now_s
        await link.request("takeoff", link.action.takeoff)
        if args.no_wait:
            print(f"vehicle {link.system_id}: taking off to {alt:g} m above home")
            return 0

        def airborne() -> bool:
            return (_name(flight.mode.latest) == "HOLD" and flight.mode.sim_s > t_sent
                    and flight.landed_state() == "IN_AIR" and abs(flight.relative_alt() - alt) <= args.tolerance)  # fmt: skip

        await clock.until(airborne, args.sim_timeout, lambda: (
            f"takeoff: not hovering within {args.tolerance:g} m of {alt:g} m after {args.sim_timeout:g} s of simulation time"
            f" (at {flight.relative_alt():.2f} m, {px4_label(_name(flight.mode.latest) or '?')})"))  # fmt: skip
        print(f"vehicle {link.system_id}: airborne at {flight.relative_alt():.2f} m above home (target {alt:g} m),"
              f" AUTO.LOITER, t = {clock.now_s:.2f} s")  # fmt: skip
    return 0


async def _disarm_delay(link: Link) -> float:
    """COM_DISARM_LAND (s; negative: the vehicle never disarms by itself)."""
    return float(await link.request("reading COM_DISARM_LAND", lambda: link.param.get_param_float("COM_DISARM_LAND")))


async def _wait_down(link: Link, clock: SimClock, flight: _Flight, what: str, args: argparse.Namespace,
                     need_flight: bool) -> str:  # fmt: skip
    """Wait until on the ground (after having flown, if ``need_flight``) and disarmed if the vehicle disarms itself."""
    disarms = await _disarm_delay(link) >= 0

    def down() -> bool:
        state = flight.landed_state()
        return state == "ON_GROUND" and (flight.airborne_seen or not need_flight)

    await clock.until(down, args.sim_timeout, lambda: (
        f"{what}: not on the ground after {args.sim_timeout:g} s of simulation time (at {flight.relative_alt():.2f} m,"
        f" {(_name(flight.landed.latest) or '?').lower().replace('_', ' ')})"))  # fmt: skip
    t_down = clock.now_s
    if disarms:
        await clock.until(lambda: flight.armed.latest is False, args.sim_timeout, lambda: (
            f"{what}: on the ground at t = {t_down:.2f} s but still armed after {args.sim_timeout:g} s of simulation time"))  # fmt: skip
        return f"on the ground at t = {t_down:.2f} s, disarmed at t = {clock.now_s:.2f} s"
    return f"on the ground at t = {t_down:.2f} s (COM_DISARM_LAND < 0: stays armed)"


async def run_land(args: argparse.Namespace) -> int:
    return await _come_down(args, "land", "landing", "", need_flight=False)


async def run_rtl(args: argparse.Namespace) -> int:
    return await _come_down(args, "rtl", "returning to launch", "returned home, ", need_flight=True)


async def _come_down(args: argparse.Namespace, what: str, started: str, done: str, need_flight: bool) -> int:
    """Land or return (``what``); unless --no-wait, until on the ground (and disarmed, see _wait_down)."""
    async with _link(args) as link:
        clock = await link.clock()
        flight = _Flight(link)
        await link.request(what, link.action.land if what == "land" else link.action.return_to_launch)
        if args.no_wait:
            print(f"vehicle {link.system_id}: {started}")
            return 0
        print(f"vehicle {link.system_id}: {done}{await _wait_down(link, clock, flight, what, args, need_flight=need_flight)}")
    return 0


# --- goto ------------------------------------------------------------------------------------------
async def vehicle_home(link: Link) -> Home:
    """The vehicle's home (HOME_POSITION) as a :class:`Home`; NoVehicle if it sends none.

    Waited for in simulation time: at --speed max on a loaded machine 2 s of simulation time can
    take longer than any fixed wall-time wait (the clock's stall detection is the wall-time net).
    """
    clock = await link.clock()
    watch = link.watch(link.telemetry.subscribe_home())
    try:
        await clock.until(lambda: watch.latest is not None, HOME_WAIT_S, lambda: "")
    except VehicleFailed:
        raise NoVehicle(f"vehicle {link.system_id} sent no HOME_POSITION within {HOME_WAIT_S:g} s of simulation time") from None
    home = watch.latest
    assert home is not None
    return Home(float(home.latitude_deg), float(home.longitude_deg), float(home.absolute_altitude_m))


def _goto_report(target: UavTarget, pv: Any, yaw_deg: float | None, frame: str) -> tuple[float, float | None, dict[str, Any]]:
    p = pv.position
    ned = (float(p.north_m), float(p.east_m), float(p.down_m))
    error = target.error_m(*ned)
    yaw_error = None if target.yaw_ned_deg is None or yaw_deg is None else abs(wrap_180(yaw_deg - target.yaw_ned_deg))
    data = {"target_ned_m": target.ned, "target_enu_m": target.enu, "position_ned_m": ned,
            "position_enu_m": (ned[1], ned[0], -ned[2]), "error_m": error, "speed_m_s": _speed(pv),
            "yaw_error_deg": yaw_error, "frame": frame}  # fmt: skip
    return error, yaw_error, data


def _speed(pv: Any) -> float:
    """|v| (m/s) of a PositionVelocityNed."""
    v = pv.velocity
    return math.hypot(float(v.north_m_s), float(v.east_m_s), float(v.down_m_s))


def _goto_reached(target: UavTarget, pv: Any, tolerance_m: float) -> bool:
    p = pv.position
    return target.reached(float(p.north_m), float(p.east_m), float(p.down_m), _speed(pv), tolerance_m)


def _goto_left(target: UavTarget, pv: Any, tolerance_m: float, frame: str) -> str:
    """The timeout message's "N m left", and the speed when within tolerance but not stopped."""
    error = _goto_report(target, pv, None, frame)[0]
    moving = f" (within it, but still moving at {_speed(pv):.2f} m/s)" if error <= tolerance_m else ""
    return f"{error:.2f} m left{moving}"


async def run_goto(args: argparse.Namespace) -> int:
    target = uav_target(args.x, args.y, args.z, args.frame, args.yaw)  # before anything is sent (exit 2)
    async with _link(args) as link:
        clock = await link.clock()
        home = await vehicle_home(link)
        pv = link.watch(link.telemetry.subscribe_position_velocity_ned())
        attitude = link.watch(link.telemetry.subscribe_attitude_euler())
        lat, lon, alt, yaw = target.geodetic(home)
        await link.request("goto", lambda: link.action.goto_location(lat, lon, alt, yaw))
        await clock.until(lambda: pv.latest is not None, CONFIRM_S, lambda: "goto: no LOCAL_POSITION_NED from the vehicle")

        def there() -> bool:
            return _goto_reached(target, pv.latest, args.tolerance)

        reached = True
        if not args.no_wait:
            await clock.until(there, args.sim_timeout, lambda: (
                f"goto: not within {args.tolerance:g} m of the target after {args.sim_timeout:g} s of simulation time:"
                f" {_goto_left(target, pv.latest, args.tolerance, args.frame)}"))  # fmt: skip
        else:
            reached = there()
        yaw_now = None if attitude.latest is None else float(attitude.latest.yaw_deg)
        err, yaw_err, data = _goto_report(target, pv.latest, yaw_now, args.frame)
        data |= {"system_id": link.system_id, "t": clock.now_s, "reached": reached, "tolerance_m": args.tolerance}
        where = _xyz(data["position_enu_m"] if args.frame == "enu" else data["position_ned_m"])
        yaw_text = "" if yaw_err is None else f", yaw {yaw_err:.1f} deg off"
        verb = "at" if reached else "flying; now at"
        _emit(args, f"vehicle {link.system_id}: {verb} {where} m {args.frame.upper()} from home, {err:.3f} m from the target"
                    f" (tolerance {args.tolerance:g} m){yaw_text}, t = {clock.now_s:.2f} s", data)  # fmt: skip
    return 0


def _xyz(v: tuple[float, ...] | list[float]) -> str:
    return vector(v, ".2f")


# --- ee ----------------------------------------------------------------------------------------------
class _EeTracker:
    """UAVM_EE_STATE of this vehicle: the latest state and :class:`Settle` fed from ``since_s`` on."""

    def __init__(self, link: Link) -> None:
        self.latest: dict[str, Any] | None = None
        self.settle = Settle()
        self.since_s = math.inf
        self.settled = False
        link.background(self._pump(link))

    async def _pump(self, link: Link) -> None:
        async for fields in link.messages("UAVM_EE_STATE"):
            self.latest = fields
            t = int(fields["time_boot_ms"]) / 1000.0
            if t >= self.since_s:
                self.settled = self.settle.update(t, fields)


def _ee_refusal(link: Link, mark: int) -> tuple[str | None, str | None]:
    """(refusal text, beyond-reach notice) among the vehicle's texts after ``mark``."""
    refusal = notice = None
    for text in link.texts.since(mark):
        lowered = text.text.lower()
        if "end-effector" not in lowered:
            continue
        if text.severity >= WARNING_LEVEL and refusal is None:
            refusal = text.text
        elif "beyond reach" in lowered and notice is None:
            notice = text.text
    return refusal, notice


async def run_ee(args: argparse.Namespace) -> int:
    if len(args.rpy) not in (0, 3):
        raise UavmError(f"ee takes X Y Z or X Y Z ROLL PITCH YAW, got {3 + len(args.rpy)} numbers")
    target = ee_target(args.x, args.y, args.z, *args.rpy)  # before anything is sent (exit 2)
    async with _link(args) as link:
        await link.dialect()
        clock = await link.clock()
        ee = _EeTracker(link)
        mark = link.texts.mark()
        await link.send_direct("UAVM_EE_SETPOINT", {"time_boot_ms": max(clock.now_ms, 0), **target.fields()})
        t_sent, wall_sent = clock.now_s, time.monotonic()
        ee.since_s = t_sent
        await clock.until(lambda: clock.now_s >= t_sent + REFUSAL_WINDOW_S and time.monotonic() >= wall_sent + REFUSAL_WINDOW_WALL_S
                          and ee.latest is not None, REFUSAL_WINDOW_S + CONFIRM_S,
                          lambda: "ee: no UAVM_EE_STATE from the vehicle")  # fmt: skip
        refusal, notice = _ee_refusal(link, mark)
        if refusal is not None:
            raise Refused(f"ee refused by vehicle {link.system_id}: {refusal}")
        outcome = "sent"
        if not args.no_wait:
            outcome = await _wait_ee(link, clock, ee, target, args, mark)
        state = ee.latest
        assert state is not None
        position_error, angle_error = target.errors(state)
        data = {"system_id": link.system_id, "t": clock.now_s, "outcome": outcome, "target_f": target.fields(),
                "x_e_f": {k: state[k] for k in ("x", "y", "z", "roll", "pitch", "yaw")},
                "error_m": position_error, "error_deg": math.degrees(angle_error), "contact": bool(state["contact"]),
                "force_n": contact_force_n(state), "notice": notice}  # fmt: skip
        contact = f", in contact, |F| {contact_force_n(state):.1f} N" if state["contact"] else ""
        _emit(args, f"vehicle {link.system_id}: end-effector {outcome}: x_e {_xyz([state[k] for k in ('x', 'y', 'z')])} m in {{f}},"
                    f" {position_error:.3f} m / {math.degrees(angle_error):.1f} deg from the set-point{contact}, t = {clock.now_s:.2f} s"
                    + (f" ({notice})" if notice else ""), data)  # fmt: skip
    return 0


async def _wait_ee(link: Link, clock: SimClock, ee: _EeTracker, target: EeTarget, args: argparse.Namespace, mark: int) -> str:
    """Wait for the end-effector: "reached", "stopped in contact" or "stopped short (beyond reach)"."""
    angle_tol = math.radians(args.angle_tolerance)
    result: list[str] = []

    def done() -> bool:
        state = ee.latest
        if state is None or not ee.settled:  # still moving: pushed against a wall it may pass the set-point
            return False
        pos, ang = target.errors(state)
        if pos <= args.tolerance and ang <= angle_tol:
            result.append("reached")
        elif state["contact"]:
            result.append("stopped in contact")
        elif _ee_refusal(link, mark)[1] is not None:
            result.append("stopped short (beyond reach)")
        return bool(result)

    def failure() -> str:
        state = ee.latest or {}
        pos, ang = target.errors(state) if state else (math.nan, math.nan)
        return (f"ee: not within {args.tolerance:g} m / {args.angle_tolerance:g} deg of the set-point after {args.sim_timeout:g} s"
                f" of simulation time: {pos:.3f} m / {math.degrees(ang):.1f} deg left")  # fmt: skip

    await clock.until(done, args.sim_timeout, failure)
    return result[0]

