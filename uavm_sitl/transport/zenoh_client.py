"""Receive a vehicle's Zenoh telemetry as typed samples, for tests, the ground client and scripts.

Keys, payloads and sample classes are those of :mod:`uavm_sitl.contracts.protocol.zenoh_schema`.

- :func:`open_session` (endpoint) -> ``zenoh.Session``: a peer (default) or
  client session that connects to ``endpoint`` only (the vehicle's ``zenoh
  listen`` endpoint from its readiness line, or a router), listens on nothing
  and does no multicast scouting. Raises :class:`~uavm_sitl.contracts.errors.UavmError`
  if the endpoint cannot be reached within ``timeout_s`` (wall time).
  ``credentials`` (:class:`~uavm_sitl.transport.zenoh_security.Credentials`, from
  :func:`~uavm_sitl.transport.zenoh_security.load_credentials`): the user and password a
  vehicle started with ``--zenoh-auth`` (or its router) asks for; without them,
  or with wrong ones, zenoh refuses the connection and this raises.
- :func:`subscribe` (session or endpoint, sysid, callback, credentials=None) -> :class:`Subscription`:
  ``callback(sample)`` for every decoded sample, in sequence order per key, on
  a thread of this module, one per key (see below). A payload that does
  not decode goes to ``on_error(key, exc)`` (default: logged as an error), never
  to the callback.
- :class:`TelemetryStream`: the same into a bounded queue, read with
  :meth:`~TelemetryStream.get` (wall-time timeout) or by iteration. When the
  queue is full the zenoh thread waits, which back-pressures the vehicle:
  with ``firmware-sim --zenoh-delivery block`` samples are delayed, never
  dropped; with the default ``drop`` the vehicle drops what this subscriber
  has no room for (gaps in the sequence numbers) and runs on.

Each key's puts wait for its callback in a channel of :data:`CHANNEL_PUTS` puts,
emptied by a thread of this module (one per key). zenoh-python's own callback
threads are fed by channels of 256 puts, which keep filling while the callback
waits: at ``--speed max`` about 1.3 MiB per key before the vehicle is held
back, memory the allocator keeps afterwards. Calling the callback on zenoh's
receiving thread instead (``Callback(..., indirect=False)``) needs no channel,
but costs that thread the GIL for every put: single-step puts (``--speed`` 1)
then came 4 times slower and stalled the vehicle for up to 26 s under load.
So a callback that waits holds its key back at once, and once its channel is
full, zenoh's receiving thread: every key of the session, and the vehicle's
reliable publishers (lossless back-pressure). :meth:`Subscription.close` waits
for the callbacks (the one in progress and the puts still queued): release a
waiting callback before closing, as :meth:`TelemetryStream.close` does (and the
exit handler, which closes the streams before the subscriptions).

Close what you open (``with`` works): zenoh 1.x can hang interpreter exit while
a Python callback is still declared, so everything opened here is also closed
at exit.

Example::

    from uavm_sitl.transport.zenoh_client import TelemetryStream
    with TelemetryStream("tcp/127.0.0.1:40123", sysid=1) as stream:
        for sample in stream:
            print(type(sample).__name__, sample.step, sample.t)
"""

from __future__ import annotations

import atexit
import logging
import queue
import threading
from collections.abc import Callable, Iterable, Iterator
from types import TracebackType
from typing import Any, Self

from uavm_sitl.contracts.errors import ProtocolError, UavmError
from uavm_sitl.contracts.protocol.zenoh_schema import Kind, Sample, check_endpoint, decode, key_of
from uavm_sitl.transport.zenoh_security import Credentials, apply, subscriber_entries

__all__ = ["ALL_KINDS", "Subscription", "TelemetryStream", "open_session", "subscribe"]

ALL_KINDS: tuple[Kind, ...] = tuple(Kind)
DEFAULT_CONNECT_TIMEOUT_S = 5.0
DEFAULT_QUEUE_SAMPLES = 1 << 16  # per stream; a full queue back-pressures the vehicle (or it drops: --zenoh-delivery)
_PUT_RETRY_S = 0.1  # the callback re-checks for close this often while the queue is full
#: Puts one key's channel holds between zenoh and its callback thread; a full one holds zenoh back (see the module).
CHANNEL_PUTS = 16

_log = logging.getLogger("uavm_sitl.zenoh")
_open_subscriptions: set[Subscription] = set()  # closed at exit; a subscription lives until closed
_open_streams: set[TelemetryStream] = set()  # closed at exit first: a full queue holds its callback back

ErrorHandler = Callable[[str, ProtocolError], None]


def _import_zenoh() -> Any:
    try:
        import zenoh
    except ImportError:
        raise UavmError("zenoh is not installed: pip install 'eclipse-zenoh>=1,<2'") from None
    return zenoh


def open_session(
    endpoint: str,
    *,
    mode: str = "peer",
    timeout_s: float = DEFAULT_CONNECT_TIMEOUT_S,
    credentials: Credentials | None = None,
) -> Any:
    """A zenoh session connected to ``endpoint`` (e.g. ``tcp/127.0.0.1:40123``); UavmError if unreachable or refused."""
    check_endpoint(endpoint)
    if mode not in ("peer", "client"):
        raise UavmError(f"mode must be 'peer' or 'client', got {mode!r}")
    zenoh = _import_zenoh()
    conf = zenoh.Config()
    conf.insert_json5("mode", f'"{mode}"')
    conf.insert_json5("connect/endpoints", f'["{endpoint}"]')
    conf.insert_json5("connect/exit_on_failure", "true")
    conf.insert_json5("connect/timeout_ms", str(max(1, round(timeout_s * 1000))))
    conf.insert_json5("listen/endpoints", "[]")
    conf.insert_json5("scouting/multicast/enabled", "false")
    apply(conf, subscriber_entries(credentials))
    try:
        return zenoh.open(conf)
    except Exception as exc:
        # zenoh says the same for a refused handshake as for nobody listening: name both causes
        why = (f" (refused as user {credentials.user!r}? check the password, or the vehicle's --zenoh-auth subscribers)"
               if credentials is not None else " (a vehicle with --zenoh-auth accepts only subscribers with credentials)")
        raise UavmError(f"zenoh: cannot connect to {endpoint}: {exc}{why}") from None


def _log_error(key: str, exc: ProtocolError) -> None:
    _log.error("zenoh: undecodable payload on %s: %s", key, exc)


def _deliver(channel: Any, handle: Callable[[Any], None], key: str) -> None:
    """Each put of one key's channel to ``handle``, in order, until the subscriber is undeclared and its channel empty."""
    for zsample in channel:
        try:
            handle(zsample)
        except Exception:  # a failing callback must not stop the key: its channel would fill and hold zenoh back
            _log.exception("zenoh: the callback failed on %s", key)


class Subscription:
    """Subscribers on a vehicle's keys; :meth:`close` undeclares them (and closes the session if it opened it)."""

    def __init__(
        self,
        source: Any,
        sysid: int,
        callback: Callable[[Sample], None],
        *,
        kinds: Iterable[Kind] = ALL_KINDS,
        on_error: ErrorHandler | None = None,
        mode: str = "peer",
        credentials: Credentials | None = None,
    ) -> None:
        kinds = tuple(Kind(k) for k in kinds)
        keys = [key_of(kind, sysid) for kind in kinds]  # validates sysid before anything opens
        self.sysid = sysid
        self._owns_session = isinstance(source, str)
        self.session = open_session(source, mode=mode, credentials=credentials) if isinstance(source, str) else source
        self._callback = callback
        self._on_error = on_error or _log_error
        self._lock = threading.Lock()
        self.closed = False
        self._subscribers: list[Any] = []
        self._threads: list[threading.Thread] = []
        channel = _import_zenoh().handlers.FifoChannel
        try:
            for kind, key in zip(kinds, keys, strict=True):
                subscriber = self.session.declare_subscriber(key, channel(CHANNEL_PUTS))
                self._subscribers.append(subscriber)
                thread = threading.Thread(target=_deliver, args=(subscriber.handler, self._handler(kind, key), key),
                                          name=f"uavm-zenoh {key}", daemon=True)  # fmt: skip
                thread.start()
                self._threads.append(thread)
        except BaseException:
            self.close()
            raise
        _open_subscriptions.add(self)

    def _handler(self, kind: Kind, key: str) -> Callable[[Any], None]:
        callback, on_error = self._callback, self._on_error

        def handle(zsample: Any) -> None:
            try:
                samples = decode(zsample.payload.to_bytes(), kind)
            except ProtocolError as exc:
                on_error(key, exc)
                return
            for sample in samples:
                callback(sample)

        return handle

    def close(self) -> None:
        """Undeclare the subscribers, wait for their callbacks (the one in progress and the puts still queued),
        then close the session if this opened it. Idempotent."""
        with self._lock:
            if self.closed:
                return
            self.closed = True
        for subscriber in self._subscribers:
            subscriber.undeclare()
        self._subscribers.clear()
        current = threading.current_thread()
        for thread in self._threads:
            if thread is not current:  # closed from a callback: that one returns after this
                thread.join()
        if self._owns_session:
            self.session.close()
        _open_subscriptions.discard(self)

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def subscribe(
    source: Any,
    sysid: int,
    callback: Callable[[Sample], None],
    *,
    kinds: Iterable[Kind] = ALL_KINDS,
    on_error: ErrorHandler | None = None,
    mode: str = "peer",
    credentials: Credentials | None = None,
) -> Subscription:
    """``callback(sample)`` for every sample of vehicle ``sysid``; ``source`` a zenoh Session or an endpoint."""
    return Subscription(source, sysid, callback, kinds=kinds, on_error=on_error, mode=mode, credentials=credentials)


class TelemetryStream:
    """A vehicle's samples in a bounded queue (full: the vehicle is back-pressured; it drops unless --zenoh-delivery block)."""

    def __init__(
        self,
        source: Any,
        sysid: int,
        *,
        kinds: Iterable[Kind] = ALL_KINDS,
        maxsize: int = DEFAULT_QUEUE_SAMPLES,
        mode: str = "peer",
        credentials: Credentials | None = None,
    ) -> None:
        self._queue: queue.Queue[Sample] = queue.Queue(maxsize)
        self.errors: list[str] = []  # "key: reason" of every undecodable payload
        self._closing = threading.Event()
        self.subscription = Subscription(
            source, sysid, self._put, kinds=kinds, on_error=self._error, mode=mode, credentials=credentials
        )
        _open_streams.add(self)

    @property
    def session(self) -> Any:
        return self.subscription.session

    def _put(self, sample: Sample) -> None:
        while not self._closing.is_set():
            try:
                self._queue.put(sample, timeout=_PUT_RETRY_S)
                return
            except queue.Full:
                continue

    def _error(self, key: str, exc: ProtocolError) -> None:
        self.errors.append(f"{key}: {exc}")
        _log_error(key, exc)

    def get(self, timeout: float | None = None) -> Sample:
        """The next sample; TimeoutError after ``timeout`` s of wall time without one."""
        try:
            return self._queue.get(timeout=timeout)
        except queue.Empty:
            raise TimeoutError(f"no Zenoh sample from vehicle {self.subscription.sysid} in {timeout} s") from None

    def drain(self) -> list[Sample]:
        """Every sample queued now, without waiting."""
        out: list[Sample] = []
        while True:
            try:
                out.append(self._queue.get_nowait())
            except queue.Empty:
                return out

    def __iter__(self) -> Iterator[Sample]:
        while True:
            yield self.get()

    def close(self) -> None:
        """Stop receiving (queued samples stay readable with :meth:`drain`)."""
        self._closing.set()  # first: closing waits for a callback held back by a full queue
        self.subscription.close()
        _open_streams.discard(self)

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()


@atexit.register
def _close_all() -> None:
    for stream in list(_open_streams):
        stream.close()
    for subscription in list(_open_subscriptions):
        subscription.close()
