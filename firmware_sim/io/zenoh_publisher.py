"""The vehicle's Zenoh publisher: arm wrenches, passivity and the state (truth and estimate), every control step.

Interface (used by :mod:`firmware_sim.io.node`):

- :class:`ZenohSettings` and :func:`check_settings`: ``--zenoh-mode``,
  ``--zenoh-listen``, ``--zenoh-connect``, ``--zenoh-auth``, ``--zenoh-delivery``, validated without
  importing zenoh (the access file is read and checked here, before anything binds).
- :func:`open_publisher` (sysid, dT, settings, speed) -> :class:`ZenohPublisher`,
  or None when the mode is ``off`` (zenoh is then never imported). Raises
  :class:`~uavm_sitl.contracts.errors.UavmError` when the session cannot be opened (the
  listen endpoint is taken, the router cannot be reached, zenoh is missing).
- :meth:`ZenohPublisher.publish` (every step, right after the vehicle step),
  :meth:`~ZenohPublisher.flush`, :meth:`~ZenohPublisher.close` (flushes first),
  :attr:`~ZenohPublisher.endpoint` and :meth:`~ZenohPublisher.describe` for
  the readiness line.

Keys and payloads are those of :mod:`uavm_sitl.contracts.protocol.zenoh_schema`;
:func:`state_record` is what a step's record puts on the ``state`` key.

Session. ``peer`` (default): the session listens on ``tcp/127.0.0.1:<free
port>`` (``--zenoh-listen`` to choose; port 0 means "pick a free one", chosen
by binding port 0 first because zenoh does not report the port it bound) and
optionally connects to ``--zenoh-connect``; no router is needed, subscribers
connect to the listen endpoint. ``client``: the session connects to the router
at ``--zenoh-connect`` and listens on nothing. Multicast scouting is disabled
in both (CI machines may lack multicast), so nothing is discovered that was
not named. ``off``: no session.

Access control (``--zenoh-auth FILE``, :mod:`uavm_sitl.transport.zenoh_security`): a peer
accepts only the subscribers of the access file (zenoh's user/password
handshake) and lets them do nothing but subscribe to ``uavm/<sysid>/**``; the
dictionary file zenoh needs exists only while the session opens (mode 0600, a
private temporary folder). A client presents the vehicle's credentials to its
router, which enforces (``zenoh_security.router_config``). ``--zenoh-auth`` with
a peer's ``--zenoh-connect`` is refused: the remote would not be authenticated,
so the vehicle's ACL would send it nothing.

Delivery (``--zenoh-delivery``). ``drop`` (default): publishers are reliable
with congestion control DROP, and a put never waits
(:func:`~uavm_sitl.transport.zenoh_limits.queue_entries`): when a subscriber does
not keep up, the samples its link has no room for are dropped, for that
subscriber only, which it sees as gaps in the sequence numbers (``uavm-gcs
record`` and ``monitor`` count them). A slow or stalled subscriber never holds
the vehicle back: the control loop and the MAVLink links run at their pace
(``tests/sitl/test_zenoh_limits.py``, in peer mode and through a router, whose
forwarding never waits either). A subscriber that keeps up receives every
step. The other publisher options are the same in both: priority DATA (the
vehicle's only traffic), not express (express would send every put in a batch
of its own: more system calls, and congestion sooner). ``block``: the lossless
choice, for a recorder that needs every sample at ``--speed max``. Congestion
control BLOCK: a put waits for room in zenoh's transmission queue, so a
subscriber that does not keep up holds the vehicle's loop (and its MAVLink
output) back once the loopback buffers are full (~13000 steps of single-step
puts, ~100000 steps of batched ones); simulation time then advances at the
subscriber's pace, and a flush that waited :data:`SLOW_FLUSH_S` or more is
logged as a warning. The waits come in lumps (single puts waited 7.5 s for a
subscriber reading at 60 % of the vehicle's rate), so :data:`BLOCK_CLOSE_S`
raises zenoh's ``transport/link/tx/queue/congestion_control/block/
wait_before_close`` from its 5 s default: a put that waits longer (a hung
subscriber) makes zenoh close the link to that subscriber (an ERROR in zenoh's
own log, ``RUST_LOG=error``) and the vehicle runs on. If the vehicle stops
while a subscriber holds it back, what is still queued for that subscriber
can be lost; a subscriber that keeps up receives every step through the last
one. Either way the listener takes :func:`~uavm_sitl.transport.zenoh_limits.listener_entries`'
limits, so idle connections cannot keep subscribers out.

Batching, in simulation time. At ``--speed`` <= 1 every step is one put per key.
Faster, :func:`batch_steps_for` puts ``N`` steps per payload, N chosen so that a
batch spans at most :data:`MAX_BATCH_WALL_S` of wall time when paced
(N = speed * 1 ms / dT, so speed 10 batches 10 steps), and at most
:data:`MAX_BATCH_STEPS` steps at ``--speed max``. A partial batch is flushed by
:meth:`~ZenohPublisher.flush` and :meth:`~ZenohPublisher.close`.

Failures at run time (a put raising) never stop the vehicle: they are logged as
errors (the first with its traceback, then every :data:`LOG_EVERY_FAILURES`-th)
and the samples of that put are lost, which subscribers see as a gap in the
sequence numbers.
"""

from __future__ import annotations

import logging
import math
import socket
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

from uavm_sitl.contracts.errors import ProtocolError, UavmError
from uavm_sitl.contracts.protocol.zenoh_schema import (
    STATE_HALF,
    STATE_HEAD,
    Kind,
    PayloadBuffer,
    check_endpoint,
    encoding_of,
    key_of,
)
from uavm_sitl.contracts.rotations import mat3_vec, rows_quaternion
from uavm_sitl.transport.zenoh_limits import BLOCK_CLOSE_S, listener_entries, queue_entries
from uavm_sitl.transport.zenoh_security import (
    VehicleAccess,
    apply,
    load_access,
    private_dictionary,
    vehicle_entries,
)

if TYPE_CHECKING:
    from firmware_sim.core.kinematics import Sensed
    from firmware_sim.core.truth import TruthState
    from firmware_sim.core.vehicle import StepRecord

ZenohMode = Literal["peer", "client", "off"]
ZENOH_MODES: tuple[ZenohMode, ...] = ("peer", "client", "off")
Delivery = Literal["drop", "block"]
#: drop: a subscriber that does not keep up loses samples; block: it holds the vehicle back (lossless).
DELIVERIES: tuple[Delivery, ...] = ("drop", "block")
DEFAULT_LISTEN = "tcp/127.0.0.1:0"  # loopback, a free port
#: A batch spans at most this much wall time (s) when the loop is paced (--speed X).
MAX_BATCH_WALL_S = 0.001
#: Steps per batch at most (--speed max): 50 ms of simulation time, ~4 KB per passivity payload.
MAX_BATCH_STEPS = 50
#: After the first failed put, one log line per this many failures.
LOG_EVERY_FAILURES = 1000
#: Attempts at a free listen port (another process may take the probed port first).
PORT_ATTEMPTS = 5
#: How long a peer waits for an explicit --zenoh-connect endpoint at startup (ms).
CONNECT_TIMEOUT_MS = 3000
#: A flush that waited this long (s of wall time) is logged with ``block``: a subscriber is holding the vehicle back.
SLOW_FLUSH_S = 0.5

_log = logging.getLogger("firmware_sim.zenoh")
_pack_head, _pack_half = STATE_HEAD.pack, STATE_HALF.pack


@dataclass(frozen=True)
class ZenohSettings:
    """The vehicle's Zenoh session, as given on the command line (validated by :func:`check_settings`)."""

    mode: ZenohMode = "peer"
    listen: str | None = None  # peer only; None: DEFAULT_LISTEN
    connect: str | None = None  # client: the router (required); peer: optional
    access: VehicleAccess | None = field(default=None, repr=False)  # --zenoh-auth; None: open to anyone
    delivery: Delivery = "drop"  # --zenoh-delivery


def check_settings(
    mode: str, listen: str | None = None, connect: str | None = None, auth: Path | None = None,
    delivery: str | None = None,
) -> ZenohSettings:
    """Validated settings; UavmError saying what is wrong (nothing is opened here; ``auth`` is read and checked)."""
    if mode not in ZENOH_MODES:
        raise UavmError(f"--zenoh-mode must be one of {', '.join(ZENOH_MODES)}, got {mode!r}")
    if delivery is not None and delivery not in DELIVERIES:
        raise UavmError(f"--zenoh-delivery must be one of {', '.join(DELIVERIES)}, got {delivery!r}")
    if mode == "off" and delivery is not None:
        raise UavmError("--zenoh-delivery needs --zenoh-mode peer or client, not off")
    try:
        if listen is not None:
            check_endpoint(listen)
        if connect is not None:
            check_endpoint(connect)
    except ProtocolError as exc:
        raise UavmError(f"--zenoh-listen/--zenoh-connect: {exc}") from None
    if mode == "off" and (listen is not None or connect is not None):
        raise UavmError("--zenoh-listen and --zenoh-connect need --zenoh-mode peer or client, not off")
    if mode == "client" and connect is None:
        raise UavmError("--zenoh-mode client needs --zenoh-connect ENDPOINT (the router, e.g. tcp/127.0.0.1:7447)")
    if mode == "client" and listen is not None:
        raise UavmError("--zenoh-listen is for --zenoh-mode peer; a client only connects")
    access = None
    if auth is not None:
        if mode == "off":
            raise UavmError("--zenoh-auth needs --zenoh-mode peer or client, not off")
        if mode == "peer" and connect is not None:
            raise UavmError("--zenoh-auth with a peer's --zenoh-connect: the remote is not authenticated, so the "
                            "access control would send it nothing; use --zenoh-mode client with a router that enforces")  # fmt: skip
        access = load_access(auth)
        if mode == "client" and access.vehicle is None:
            raise UavmError(f"{access.source}: --zenoh-mode client needs the vehicle's credentials "
                            "('vehicle: {user, password}') to present to the router")  # fmt: skip
    return ZenohSettings(mode, listen, connect, access, delivery or "drop")  # type: ignore[arg-type]  # checked above


def batch_steps_for(speed: float | None, dt: float) -> int:
    """Steps per put: 1 at speed <= 1; speed * MAX_BATCH_WALL_S / dT (1..MAX_BATCH_STEPS) above; the max for 'max'."""
    if speed is None:
        return MAX_BATCH_STEPS
    if speed <= 1.0:
        return 1
    return max(1, min(MAX_BATCH_STEPS, math.floor(speed * MAX_BATCH_WALL_S / dt + 1e-9)))


def open_publisher(
    sysid: int, dt: float, settings: ZenohSettings, speed: float | None
) -> ZenohPublisher | None:
    """The vehicle's publisher, or None in mode ``off``; UavmError if the session cannot be opened."""
    if settings.mode == "off":
        return None
    return ZenohPublisher(sysid, dt, settings, batch_steps_for(speed, dt))


def describe_access(access: VehicleAccess | None, mode: str) -> str:
    """The readiness line's note on access control ("" when there is none); never a password."""
    if access is None:
        return ""
    if mode == "client":
        return f" (as {access.vehicle.user if access.vehicle else '?'}; the router enforces access)"
    users = len(access.subscribers)
    return f" (access control: {users} subscriber{'s' if users != 1 else ''}, nobody else publishes)"


def _sensed_half(sensed: Sensed) -> bytes:
    """A state record's half from the controllers' view, packed: r_f, quaternion, v_g, w_f, q_m."""
    R_f = (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = sensed.R_f.tolist()
    x, y, z = sensed.r_f.tolist()
    qx, qy, qz, qw = rows_quaternion(R_f)
    v0, v1, v2, w0, w1, w2 = sensed.xi_q.tolist()[:6]  # body twist of {f}, in {f}
    return _pack_half(
        x, y, z, qx, qy, qz, qw,
        r00 * v0 + r01 * v1 + r02 * v2, r10 * v0 + r11 * v1 + r12 * v2, r20 * v0 + r21 * v1 + r22 * v2,  # gR_f v_f
        w0, w1, w2, *sensed.q_m.tolist(),
    )  # fmt: skip


def _truth_half(truth: TruthState) -> bytes:
    """A state record's half from the plant's truth, packed."""
    R_f = truth.R_f
    return _pack_half(*truth.r_f, *rows_quaternion(R_f), *mat3_vec(R_f, truth.v_f), *truth.w_f, *truth.q_m)


def state_record(record: StepRecord, step: int) -> bytes:
    """The packed ``state`` record of ``record``: step, t, the truth's half, then the estimate's.

    ``record.sensed`` is what the controllers used (the estimate); ``record.truth`` is the
    plant's state, None with ideal sensing, when the truth is ``record.sensed`` itself (so
    its half is packed once and sent twice). Packed halves rather than 40 arguments to one
    struct: ~1.3 us less per step.
    """
    estimate = _sensed_half(record.sensed)
    truth = record.truth
    return _pack_head(step, record.t) + (estimate if truth is None else _truth_half(truth)) + estimate


class ZenohPublisher:
    """One zenoh session and a publisher per key (wrench, command wrench, passivity, state) of one vehicle."""

    def __init__(self, sysid: int, dt: float, settings: ZenohSettings, batch_steps: int = 1) -> None:
        if settings.mode == "off":
            raise UavmError("a ZenohPublisher needs --zenoh-mode peer or client")
        if not 1 <= batch_steps <= MAX_BATCH_STEPS:
            raise UavmError(f"batch_steps must be 1..{MAX_BATCH_STEPS}, got {batch_steps}")
        self.sysid = sysid
        self.settings = settings
        self.batch_steps = batch_steps
        self._dt = float(dt)
        self._session, self.endpoint = _open_session(settings, sysid)
        self._buffers = {kind: PayloadBuffer(kind) for kind in Kind}
        self._wrench = self._buffers[Kind.WRENCH]
        self._command = self._buffers[Kind.COMMAND_WRENCH]
        self._passivity = self._buffers[Kind.PASSIVITY]
        self._state = self._buffers[Kind.STATE]
        self._publishers: dict[Kind, Any] = {}
        try:
            for kind in Kind:
                self._publishers[kind] = _declare_publisher(self._session, key_of(kind, sysid), kind, settings.delivery)
        except Exception as exc:
            self._session.close()
            raise UavmError(f"zenoh: cannot declare the publishers: {exc}") from None
        self._pending = 0  # steps added since the last flush
        self._t = 0.0  # s, simulation time of the latest step added
        self.failures = 0  # puts that raised
        self.closed = False

    def describe(self) -> str:
        """The readiness line's part: ``zenoh listen tcp/127.0.0.1:PORT`` (peer) or ``zenoh connect ENDPOINT``."""
        note = describe_access(self.settings.access, self.settings.mode)
        if self.settings.mode == "client":
            return f"zenoh connect {self.settings.connect}{note}"
        text = f"zenoh listen {self.endpoint}"
        text = text if self.settings.connect is None else f"{text} connect {self.settings.connect}"
        return f"{text}{note}"

    def has_subscribers(self) -> bool:
        """True when every key has a matching subscriber somewhere (zenoh's matching status)."""
        return all(publisher.matching_status.matching for publisher in self._publishers.values())

    def publish(self, record: StepRecord) -> None:
        """Add one step's samples; put them when the batch is full (every step at speed <= 1). No-op once closed."""
        if self.closed:
            return
        t = self._t = record.t
        step = round(t / self._dt)
        fx, fy, fz = record.contact_force.tolist()
        self._wrench.add(step, t, fx, fy, fz, 0.0, 0.0, 0.0)  # no environment applies a torque (yet)
        self._command.add(step, t, *record.eta_m.tolist())
        p = record.ports
        self._passivity.add(
            step, t, record.E_obs_z, record.E_obs_w, record.D_z_pc, record.D_w_pc,
            p.port_energy_th, p.port_energy_uav, p.port_energy_m, p.port_energy_m_spring_damper,
            record.pc_z_active, record.pc_w_active,
        )  # fmt: skip
        self._state.add_packed(state_record(record, step))
        self._pending += 1
        if self._pending >= self.batch_steps:
            self.flush()

    def flush(self) -> None:
        """Put every pending sample now (one put per key); never raises."""
        if self._pending == 0 or self.closed:
            return
        self._pending = 0
        started = time.monotonic()
        for kind, buffer in self._buffers.items():
            payload = buffer.take()
            if payload is None:
                continue
            try:
                self._publishers[kind].put(payload)
            except Exception:
                self._failed(kind)
        waited = time.monotonic() - started
        if waited >= SLOW_FLUSH_S and self.settings.delivery == "block":  # BLOCK at work: say why the simulation stood still
            _log.warning("zenoh: t = %.3f s: publishing waited %.1f s (wall) for a subscriber that does not keep up",
                         self._t, waited)  # fmt: skip

    def close(self) -> None:
        """Flush, undeclare the publishers and close the session; never raises, idempotent."""
        if self.closed:
            return
        self.flush()
        self.closed = True
        try:
            for publisher in self._publishers.values():
                publisher.undeclare()
            self._session.close()
        except Exception:
            _log.exception("zenoh: error while closing the session")

    def _failed(self, kind: Kind) -> None:
        self.failures += 1
        if self.failures == 1:
            _log.exception("zenoh: put on %s failed; its samples are lost (further failures are counted)",
                           key_of(kind, self.sysid))  # fmt: skip
        elif self.failures % LOG_EVERY_FAILURES == 0:
            _log.error("zenoh: %d puts failed so far", self.failures)


# --- session (I/O) ------------------------------------------------------------------------
def _import_zenoh() -> Any:
    try:
        import zenoh
    except ImportError:
        raise UavmError(
            "zenoh is not installed (pip install 'eclipse-zenoh>=1,<2'); or run with --zenoh-mode off"
        ) from None
    return zenoh


def _free_tcp_port(host: str) -> int:
    """A TCP port on ``host`` that was free a moment ago (the OS's choice for port 0)."""
    with socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


def _listen_candidates(listen: str) -> list[str]:
    """``listen`` itself, or for ``tcp/HOST:0`` a few endpoints on free ports of HOST."""
    proto, _, address = listen.partition("/")
    host, _, port = address.rpartition(":")
    if proto != "tcp" or port != "0":
        return [listen]
    bare = host.strip("[]")
    try:
        return [f"tcp/{host}:{_free_tcp_port(bare)}" for _ in range(PORT_ATTEMPTS)]
    except OSError as exc:
        raise UavmError(f"zenoh: cannot listen on {listen}: {exc}") from None


def _config(zenoh: Any, settings: ZenohSettings, listen: str | None, sysid: int = 1, dictionary: str | None = None) -> Any:
    conf = zenoh.Config()
    conf.insert_json5("mode", f'"{settings.mode}"')
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("listen/endpoints", "[]" if listen is None else f'["{listen}"]')
    conf.insert_json5("listen/exit_on_failure", "true")
    apply(conf, queue_entries(BLOCK_CLOSE_S))
    if listen is not None:
        apply(conf, listener_entries())
    # open() returns once the subscribers already known to a router are declared to us,
    # so a subscriber that was there first receives step 0
    conf.insert_json5("open/return_conditions/declares", "true")
    conf.insert_json5("connect/endpoints", "[]" if settings.connect is None else f'["{settings.connect}"]')
    if settings.connect is not None and settings.mode == "peer":
        # an endpoint named on the command line that cannot be reached is a startup error, as it is
        # for a client by zenoh's defaults (which fail at once)
        conf.insert_json5("connect/exit_on_failure", "true")
        conf.insert_json5("connect/timeout_ms", str(CONNECT_TIMEOUT_MS))
    if settings.access is not None:
        apply(conf, vehicle_entries(sysid, settings.access, settings.mode, dictionary))
    return conf


def _open(zenoh: Any, settings: ZenohSettings, listen: str | None, sysid: int) -> Any:
    """zenoh.open with the settings; a peer with access control gets its dictionary for the moment it opens."""
    if settings.access is None or settings.mode != "peer":
        return zenoh.open(_config(zenoh, settings, listen, sysid))
    with private_dictionary(settings.access.subscribers) as dictionary:
        return zenoh.open(_config(zenoh, settings, listen, sysid, dictionary))


def _open_session(settings: ZenohSettings, sysid: int = 1) -> tuple[Any, str | None]:
    """(session, listen endpoint or None); UavmError with zenoh's reason when it cannot be opened."""
    zenoh = _import_zenoh()
    zenoh.try_init_log_from_env()  # RUST_LOG=warn shows zenoh's own diagnostics
    if settings.mode == "client":
        try:
            return _open(zenoh, settings, None, sysid), None
        except Exception as exc:
            who = "" if settings.access is None or settings.access.vehicle is None else (
                f" (refused as user {settings.access.vehicle.user!r}? the router's dictionary must hold the vehicle's password)")
            raise UavmError(f"zenoh: cannot connect to {settings.connect}: {exc}{who}") from None
    candidates = _listen_candidates(settings.listen or DEFAULT_LISTEN)
    for i, endpoint in enumerate(candidates):
        try:
            return _open(zenoh, settings, endpoint, sysid), endpoint
        except Exception as exc:
            if i + 1 < len(candidates) and "in use" in str(exc):
                continue  # the probed port was taken in between: try another
            via = "" if settings.connect is None else f" connected to {settings.connect}"
            hint = " (taken: another vehicle with this --instance? --zenoh-listen tcp/127.0.0.1:0 takes any free port)"
            hint = hint if "in use" in str(exc) else ""
            raise UavmError(f"zenoh: cannot open a peer session listening on {endpoint}{via}{hint}: {exc}") from None
    raise AssertionError("unreachable")


def _declare_publisher(session: Any, key: str, kind: Kind, delivery: Delivery = "drop") -> Any:
    import zenoh

    block = delivery == "block"  # wait for a slow subscriber (lossless), or drop what it has no room for
    return session.declare_publisher(
        key,
        encoding=zenoh.Encoding(encoding_of(kind)),
        congestion_control=zenoh.CongestionControl.BLOCK if block else zenoh.CongestionControl.DROP,
        reliability=zenoh.Reliability.RELIABLE,
        priority=zenoh.Priority.DATA,
        express=False,  # let zenoh batch small messages on the link
    )
