"""The ground client's MAVSDK session with one vehicle: connect, plugins, simulation time, STATUSTEXTs, refusals.

Every ``uavm-gcs`` command that talks MAVLink runs inside one :class:`Link`::

    async with Link(args.connect, args.timeout) as link:   # NoVehicle if nobody answers in time
        await link.action.arm()

Interface
---------
- :class:`Link` -- async context manager. On entry: MAVSDK (``mavsdk.asyncio``) as a
  ground station (sysid 245, compid 190, ``ComponentType.GROUND_STATION``) on the
  ``--connect`` URL (:func:`gcs.endpoints.parse_connect`), the first autopilot within
  ``timeout_s`` wall seconds (else :class:`~gcs.errors.NoVehicle` "no vehicle at URL
  within 10 s"), its :attr:`~Link.system_id`, and a running :class:`StatusTexts` log.
  Plugins are built on first use: :attr:`~Link.telemetry`, :attr:`~Link.action`,
  :attr:`~Link.param`, :attr:`~Link.mission_raw`, :attr:`~Link.direct` (mavlink_direct;
  :meth:`~Link.dialect` loads the UAV-M dialect into it once, for UAVM_EE_STATE and
  UAVM_EE_SETPOINT). On exit, whatever happened (an error, Ctrl-C): background tasks
  cancelled (their subscriptions released), plugins destroyed, MAVSDK destroyed.
- :meth:`Link.clock` -> :class:`SimClock`: the vehicle's simulation time (``time_boot_ms``
  of ATTITUDE, 50 Hz of simulation time) and :meth:`SimClock.until`, which waits for a
  condition within so many seconds of *simulation* time (:class:`~gcs.errors.VehicleFailed`
  when it does not hold in time) and raises :class:`~gcs.errors.NoVehicle` when the
  vehicle's telemetry stops for :data:`LINK_LOSS_S` wall seconds (a lost link) or its time
  goes back (the vehicle process restarted).
- :meth:`Link.watch` -> :class:`Watch`: the latest value of a MAVSDK subscription, kept
  by a background task; :meth:`Link.messages` yields the decoded fields of one
  mavlink_direct message of this vehicle.
- :meth:`Link.request` awaits one plugin request; :meth:`Link.refusal` turns a plugin error (``ActionError``, ``ParamError``,
  ``MissionRawError``, ...) into :class:`~gcs.errors.Refused` carrying the vehicle's reason:
  the vehicle answers a refused command with COMMAND_ACK DENIED *and* a STATUSTEXT saying
  why (sent just before the ACK), so the first warning after the request, waited for at
  most :data:`REASON_WAIT_S` of wall time, is the reason. No answer at all is NoVehicle;
  when the vehicle's telemetry still arrives (:meth:`Link.heard`, :data:`HEARD_WAIT_S`) the
  message says that the vehicle ignores our commands and asks about signing (a vehicle
  that requires signatures drops unsigned or wrongly signed frames without a word).
- Signing: with ``uavm-gcs --signing-key`` the ``--connect`` endpoint leads to the local
  relay of :mod:`gcs.signing_relay` (:attr:`gcs.endpoints.Endpoint.via`); MAVSDK connects
  there, :attr:`Link.url` stays the user's URL and :attr:`Link.signed` is True.
- :func:`first` -- the first value of a subscription within a wall timeout (None if none).

Time: MAVSDK retries on wall time (commands 0.5 s, parameters and missions a few
seconds); every wait of a command here is in simulation time, with the lost-link check
as the wall-clock safety net, so a vehicle at ``--speed 10`` behaves like one at 1.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import re
import time
from collections.abc import AsyncIterator, Awaitable, Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Generic, Self, TypeVar

from gcs.endpoints import parse_connect
from gcs.errors import LINK_LOSS_S, NoVehicle, Refused, VehicleFailed

if TYPE_CHECKING:  # MAVSDK is imported when a link opens, so --help and file checks never load it
    from mavsdk.asyncio import Configuration, Mavsdk, System
    from mavsdk.asyncio.plugins.action import ActionAsync
    from mavsdk.asyncio.plugins.mavlink_direct import MavlinkDirectAsync
    from mavsdk.asyncio.plugins.mission_raw import MissionRawAsync
    from mavsdk.asyncio.plugins.param import ParamAsync
    from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

T = TypeVar("T")

GCS_SYSTEM_ID, GCS_COMPONENT_ID = 245, 190  # what MAVSDK's GROUND_STATION configuration sends as
AUTOPILOT_COMPONENT_ID = 1
#: Wall seconds to wait for the STATUSTEXT that says why a command was refused (it is sent before the ACK).
REASON_WAIT_S = 0.5
#: STATUSTEXT severities (MAVSDK StatusTextType values) that can carry a refusal's reason: WARNING and worse.
WARNING_LEVEL = 3
#: Wall seconds to wait for telemetry when a request got no answer: heard means the vehicle ignores us.
HEARD_WAIT_S = 1.0
#: A step back of the vehicle's time_boot_ms larger than this (ms) is a restart of the vehicle process.
RESTART_BACKSTEP_MS = 1000
_RESULT_NO_ANSWER = frozenset({"TIMEOUT", "NO_SYSTEM", "CONNECTION_ERROR"})
_RESULT_PARAMETER_FAILED = frozenset({"PARAMETER_ERROR"})  # ActionError of set_takeoff_altitude & co.: also a timeout
_REFUSED_PREFIX = re.compile(r"^[\w .-]*?\brefused:\s*", re.IGNORECASE)
_log = logging.getLogger("gcs.mavsdk")
_logging_routed = False


def route_mavsdk_log() -> None:
    """Send libmavsdk's own log lines (it prints them to stdout) to the ``gcs.mavsdk`` logger at debug level.

    A command's output is its own: MAVSDK's "New system on ..." lines would mix into it.
    """
    global _logging_routed  # noqa: PLW0603 - once per process
    if _logging_routed:
        return
    from mavsdk.logging import log_subscribe

    def handler(level: object, message: str, file: str | None, line: int) -> bool:
        _log.debug("%s: %s (%s:%d)", getattr(level, "name", level), message, file, line)
        return True  # handled: libmavsdk prints nothing

    log_subscribe(handler)
    _logging_routed = True


# --- STATUSTEXT log ---------------------------------------------------------------------------
@dataclass(frozen=True)
class Text:
    """One STATUSTEXT of the vehicle (MAVSDK joins chunked ones): severity 0..7 (3 warning), text, when."""

    severity: int  # MAVSDK StatusTextType: 0 debug .. 3 warning .. 7 emergency
    text: str
    sim_s: float  # simulation time it arrived at (the link's clock; -1 before the clock runs)
    wall: float  # time.monotonic() it arrived at

    @property
    def level(self) -> str:
        return ("debug", "info", "notice", "warning", "error", "critical", "alert", "emergency")[max(0, min(7, self.severity))]


class StatusTexts:
    """Every STATUSTEXT received since the link opened, in order; :meth:`mark` and :meth:`since` slice it."""

    def __init__(self) -> None:
        self.texts: list[Text] = []
        self._arrived = asyncio.Event()

    def add(self, text: Text) -> None:
        self.texts.append(text)
        self._arrived.set()

    def mark(self) -> int:
        """A position in the log: :meth:`since` gives what arrived after it."""
        return len(self.texts)

    def since(self, mark: int) -> list[Text]:
        return self.texts[mark:]

    async def first_warning(self, mark: int, wait_s: float) -> Text | None:
        """The first warning-or-worse text after ``mark``, waiting up to ``wait_s`` wall seconds for it."""
        deadline = time.monotonic() + wait_s
        while True:
            for text in self.texts[mark:]:
                if text.severity >= WARNING_LEVEL:
                    return text
            left = deadline - time.monotonic()
            if left <= 0:
                return None
            self._arrived.clear()
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(self._arrived.wait(), left)


def reason_of(text: str) -> str:
    """The vehicle's refusal text without its "<what> refused: " lead (the error message names the command)."""
    return _REFUSED_PREFIX.sub("", text, count=1).strip() or text


# --- simulation time -------------------------------------------------------------------------
class SimClock:
    """The vehicle's simulation time: ``time_boot_ms`` of every ATTITUDE (50 Hz of simulation time).

    :attr:`now_s` is the latest time seen. Waits check their condition at every tick;
    a tick that does not come within ``stall_s`` wall seconds means the link is lost.
    """

    MESSAGE = "ATTITUDE"

    def __init__(self, link: Link, stall_s: float, first_s: float | None = None) -> None:
        self._link = link
        self.stall_s = stall_s
        self.now_ms = -1
        # the first tick may take longer (the subscription starts): it gets first_s
        self.last_tick_wall = time.monotonic() + max((first_s or stall_s) - stall_s, 0.0)
        self._tick = asyncio.Event()
        self.restarted_at: tuple[int, int] | None = None  # (before, after) ms when the vehicle's time went back

    @property
    def now_s(self) -> float:
        return self.now_ms / 1000.0

    async def _pump(self) -> None:
        async for fields in self._link.messages(self.MESSAGE):
            ms = int(fields["time_boot_ms"])
            if ms < self.now_ms - RESTART_BACKSTEP_MS and self.restarted_at is None:
                self.restarted_at = (self.now_ms, ms)  # a new process behind the same link: its clock starts again
            self.now_ms = max(self.now_ms, ms)
            self.last_tick_wall = time.monotonic()
            self._tick.set()

    async def started(self) -> Self:
        """Wait for the first tick (NoVehicle if none within ``stall_s``)."""
        while self.now_ms < 0:
            await self.tick()
        return self

    async def tick(self) -> None:
        """Wait for the next tick; NoVehicle when there was none for ``stall_s`` wall seconds."""
        self._tick.clear()
        left = self.last_tick_wall + self.stall_s - time.monotonic()
        try:
            await asyncio.wait_for(self._tick.wait(), max(left, 0.0))
        except TimeoutError:
            raise NoVehicle(f"lost the vehicle: no telemetry for {self.stall_s:g} s of wall time") from None
        if self.restarted_at is not None:
            before, after = self.restarted_at
            raise NoVehicle(f"the vehicle restarted: its time went back from {before / 1000:.3f} s to {after / 1000:.3f} s")

    async def until(self, cond: Callable[[], object], within_s: float, failure: Callable[[], str]) -> float:
        """Simulation time (s) at which ``cond()`` first holds, checked at every tick.

        VehicleFailed(``failure()``) when it does not hold within ``within_s`` s of
        simulation time; NoVehicle when the telemetry stops.
        """
        await self.started()
        deadline_ms = self.now_ms + within_s * 1000.0
        while not cond():
            if self.now_ms > deadline_ms:
                raise VehicleFailed(failure())
            await self.tick()
        return self.now_s

    async def sleep(self, sim_s: float) -> float:
        """Let ``sim_s`` seconds of simulation time pass; returns the time after."""
        await self.started()
        end_ms = self.now_ms + sim_s * 1000.0
        while self.now_ms < end_ms:
            await self.tick()
        return self.now_s


# --- latest values of subscriptions ------------------------------------------------------------
class Watch(Generic[T]):
    """The latest value of one subscription (None until the first), with the simulation time it arrived at."""

    def __init__(self) -> None:
        self.latest: T | None = None
        self.count = 0
        self.sim_s = -1.0
        self._arrived = asyncio.Event()

    def _set(self, value: T, sim_s: float) -> None:
        self.latest, self.sim_s = value, sim_s
        self.count += 1
        self._arrived.set()

    async def first(self, wait_s: float) -> T | None:
        """The latest value, waiting up to ``wait_s`` wall seconds for a first one (None if none came)."""
        if self.count == 0:
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(self._arrived.wait(), wait_s)
        return self.latest


async def first(subscription: AsyncIterator[T], wait_s: float) -> T | None:
    """The first value of ``subscription`` within ``wait_s`` wall seconds (None if none came); closed after."""

    async def take() -> T | None:
        async with contextlib.aclosing(subscription) as values:  # type: ignore[type-var]
            async for value in values:
                return value
        return None

    try:
        return await asyncio.wait_for(take(), wait_s)
    except TimeoutError:
        return None


# --- the link --------------------------------------------------------------------------------
def _log_failure(task: asyncio.Task[None]) -> None:
    """A background stream that ended with an error (its Watch stops updating): say so, once."""
    if not task.cancelled() and task.exception() is not None:
        logging.getLogger("gcs").warning("uavm-gcs: a telemetry stream stopped: %r", task.exception())


class Link:
    """A MAVSDK session with the first autopilot on ``connect`` (see the module docstring)."""

    def __init__(self, connect: str, timeout_s: float) -> None:
        endpoint = parse_connect(connect)
        self.url = endpoint.mavsdk_url  # as the user gave it: what messages name
        self._connect_url = endpoint.mavsdk_connect_url  # where MAVSDK connects (the signing relay, if any)
        self.signed = endpoint.via is not None  # --signing-key: a gcs.signing_relay signs what MAVSDK sends
        self.timeout_s = timeout_s
        self.system_id = 0
        self.texts = StatusTexts()
        self._mavsdk: Mavsdk | None = None
        self._config: Configuration | None = None  # kept alive as long as the Mavsdk it configured
        self._system: System | None = None
        self._plugins: dict[str, Any] = {}
        self._tasks: list[asyncio.Task[None]] = []
        self._clock: SimClock | None = None
        self._dialect_loaded = False

    # --- lifetime ---------------------------------------------------------------------------
    async def __aenter__(self) -> Self:
        try:
            await self._open()
        except BaseException:
            await self.close()
            raise
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.close()

    async def _open(self) -> None:
        from mavsdk.asyncio import (
            ComponentType,
            Configuration,
            Mavsdk,
            MavsdkConnectionError,
        )

        route_mavsdk_log()
        self._config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
        self._mavsdk = Mavsdk(self._config)
        try:
            await self._mavsdk.add_any_connection(self._connect_url)
        except MavsdkConnectionError as exc:
            raise NoVehicle(f"cannot open {self.url}: {exc}") from None
        self._system = await self._mavsdk.first_autopilot(timeout_s=self.timeout_s)
        if self._system is None:
            raise NoVehicle(f"no vehicle at {self.url} within {self.timeout_s:g} s")
        self.system_id = await self._system.get_system_id()
        self.background(self._collect_texts())

    async def close(self) -> None:
        """Cancel the background tasks, destroy the plugins, then MAVSDK. Idempotent."""
        tasks, self._tasks = self._tasks, []
        for task in tasks:
            task.cancel()
        for task in tasks:
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await task
        plugins, self._plugins = self._plugins, {}
        for plugin in plugins.values():
            plugin.destroy()
        if self._mavsdk is not None:
            self._mavsdk.destroy()
            self._mavsdk = None
        if self._config is not None:
            self._config.destroy()
            self._config = None

    def background(self, coro: Any) -> asyncio.Task[None]:
        """Run ``coro`` until the link closes (it is cancelled then); a task that fails before is logged."""
        task: asyncio.Task[None] = asyncio.ensure_future(coro)
        task.add_done_callback(_log_failure)
        self._tasks.append(task)
        return task

    # --- plugins ------------------------------------------------------------------------------
    def _plugin(self, name: str, factory: Callable[[Any], Any]) -> Any:
        if name not in self._plugins:
            assert self._system is not None, "the link is not open"
            self._plugins[name] = factory(self._system)
        return self._plugins[name]

    @property
    def telemetry(self) -> TelemetryAsync:
        from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

        return self._plugin("telemetry", TelemetryAsync)  # type: ignore[no-any-return]

    @property
    def action(self) -> ActionAsync:
        from mavsdk.asyncio.plugins.action import ActionAsync

        return self._plugin("action", ActionAsync)  # type: ignore[no-any-return]

    @property
    def param(self) -> ParamAsync:
        from mavsdk.asyncio.plugins.param import ParamAsync

        return self._plugin("param", ParamAsync)  # type: ignore[no-any-return]

    @property
    def mission_raw(self) -> MissionRawAsync:
        from mavsdk.asyncio.plugins.mission_raw import MissionRawAsync

        return self._plugin("mission_raw", MissionRawAsync)  # type: ignore[no-any-return]

    @property
    def direct(self) -> MavlinkDirectAsync:
        from mavsdk.asyncio.plugins.mavlink_direct import MavlinkDirectAsync

        return self._plugin("direct", MavlinkDirectAsync)  # type: ignore[no-any-return]

    async def dialect(self) -> MavlinkDirectAsync:
        """mavlink_direct with the UAV-M dialect loaded (UAVM_EE_SETPOINT, UAVM_EE_STATE, ...)."""
        if not self._dialect_loaded:
            from uavm_sitl.contracts.protocol.dialect import dialect_xml_text

            await self.direct.load_custom_xml(dialect_xml_text())  # uavm.xml includes common.xml
            self._dialect_loaded = True
        return self.direct

    # --- streams -------------------------------------------------------------------------------
    async def clock(self) -> SimClock:
        """The vehicle's simulation time, started on first use and ticking (NoVehicle if it never does)."""
        if self._clock is None:
            self._clock = SimClock(self, min(self.timeout_s, LINK_LOSS_S), first_s=self.timeout_s)
            self.background(self._clock._pump())
        return await self._clock.started()

    def _now_s(self) -> float:
        return self._clock.now_s if self._clock is not None else -1.0

    async def messages(self, name: str) -> AsyncIterator[dict[str, Any]]:
        """The fields (JSON-decoded) of every ``name`` message this vehicle sends, through mavlink_direct."""
        async with contextlib.aclosing(self.direct.subscribe_message(name)) as received:
            async for message in received:
                if message.system_id == self.system_id:
                    yield json.loads(message.fields_json)

    def watch(self, subscription: AsyncIterator[T]) -> Watch[T]:
        """A :class:`Watch` kept up to date by a background task until the link closes."""
        watch: Watch[T] = Watch()

        async def pump() -> None:
            async with contextlib.aclosing(subscription) as values:  # type: ignore[type-var]
                async for value in values:
                    watch._set(value, self._now_s())

        self.background(pump())
        return watch

    async def _collect_texts(self) -> None:
        async with contextlib.aclosing(self.telemetry.subscribe_status_text()) as texts:
            async for status in texts:
                self.texts.add(Text(int(status.type), str(status.text), self._now_s(), time.monotonic()))

    async def send_direct(self, name: str, fields: dict[str, Any]) -> None:
        """Send message ``name`` (its fields; target system/component added) to the vehicle through mavlink_direct."""
        from mavsdk.asyncio.plugins.mavlink_direct import MavlinkMessage

        body = {"target_system": self.system_id, "target_component": AUTOPILOT_COMPONENT_ID, **fields}
        message = MavlinkMessage(name, GCS_SYSTEM_ID, GCS_COMPONENT_ID, self.system_id, AUTOPILOT_COMPONENT_ID, json.dumps(body))
        await self.direct.send_message(message)

    # --- refusals ------------------------------------------------------------------------------
    async def request(self, what: str, call: Callable[[], Awaitable[T]]) -> T:
        """``await call()`` (a plugin request); its plugin error becomes Refused with the vehicle's reason, or NoVehicle."""
        mark = self.texts.mark()
        try:
            return await call()
        except Exception as exc:
            if not hasattr(exc, "result"):  # not a plugin's answer (ActionError, ParamError, MissionRawError, ...)
                raise
            raise await self.refusal(what, exc, mark) from None

    async def refusal(self, what: str, exc: Exception, mark: int) -> Exception:
        """The error to raise for the plugin error ``exc`` of request ``what`` sent after texts ``mark``.

        No answer (TIMEOUT, NO_SYSTEM, CONNECTION_ERROR): NoVehicle, saying that the vehicle
        ignores our commands if it is still heard. PARAMETER_ERROR without a reason from a
        vehicle still heard (an Action parameter call that got no echo) is that too. Anything
        else: Refused with the vehicle's reason (its first warning after ``mark``) or the result's name.
        """
        result = getattr(getattr(exc, "result", None), "name", None) or type(exc).__name__
        if result in _RESULT_NO_ANSWER:
            if result == "TIMEOUT" and await self.heard():  # alive, yet deaf to us: signing is the usual cause
                return self._ignored(what, "timeout")
            return NoVehicle(f"{what}: no answer from vehicle {self.system_id} ({result.lower()})")
        unexplained = result in _RESULT_PARAMETER_FAILED and await self.texts.first_warning(mark, REASON_WAIT_S) is None
        if unexplained and await self.heard():  # Action's parameter calls report a parameter without echo like this
            return self._ignored(what, result.lower().replace("_", " "))
        return await self.refused(what, mark, result.lower().replace("_", " "))

    def _ignored(self, what: str, result: str) -> NoVehicle:
        return NoVehicle(f"{what}: vehicle {self.system_id} is heard but does not answer ({result}): the vehicle"
                         f" ignores our commands: {self._ignored_hint()}")  # fmt: skip

    async def heard(self, wait_s: float = HEARD_WAIT_S) -> bool:
        """Whether the vehicle sends telemetry now: one of its ATTITUDE messages within ``wait_s`` wall seconds."""
        return await first(self.messages(SimClock.MESSAGE), wait_s) is not None

    def _ignored_hint(self) -> str:
        if self.signed:
            return "is the signing key right (--signing-key)?"
        return "does it require signed commands (firmware-sim --signing-require)? Then pass --signing-key FILE with its key"

    async def refused(self, what: str, mark: int, fallback: str) -> Refused:
        """Refused naming ``what`` with the vehicle's reason after ``mark`` (else ``fallback``)."""
        text = await self.texts.first_warning(mark, REASON_WAIT_S)
        reason = reason_of(text.text) if text is not None else fallback
        return Refused(f"{what} refused by vehicle {self.system_id}: {reason}")
