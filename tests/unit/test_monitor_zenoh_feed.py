"""The monitor's Zenoh feed hands over between subscriptions (fake subscribers; no zenoh session, no thread)."""

from __future__ import annotations

from typing import Any

from gcs.monitor import ZenohFeed
from uavm_sitl.contracts.protocol.zenoh_schema import Kind, encode

ENDPOINT = "tcp/127.0.0.1:7453"


class _Payload:
    def __init__(self, data: bytes) -> None:
        self._data = data

    def to_bytes(self) -> bytes:
        return self._data


class _Sample:
    def __init__(self, data: bytes) -> None:
        self.payload = _Payload(data)


class FakeSubscriber:
    """A zenoh ring channel's receiving end: try_recv() the oldest put, None when empty."""

    def __init__(self) -> None:
        self.puts: list[bytes] = []

    def put(self, seq: int) -> None:
        self.puts.append(encode(Kind.WRENCH, seq, [(seq, seq * 0.001, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)]))

    def try_recv(self) -> Any:
        return _Sample(self.puts.pop(0)) if self.puts else None

    def undeclare(self) -> None:
        pass


def _feed_subscribed(token: object) -> tuple[ZenohFeed, FakeSubscriber]:
    feed = ZenohFeed(enabled=False)
    feed.enabled = True  # no worker: the test declares the subscribers as the worker would
    feed.want(7, ENDPOINT, token)
    subscriber = FakeSubscriber()
    feed._subscribers, feed._installed = [(Kind.WRENCH, subscriber)], (7, ENDPOINT, token)
    return feed, subscriber


def test_the_installed_subscription_is_drained_in_order() -> None:
    feed, subscriber = _feed_subscribed((1, 0))
    for seq in (0, 1, 2):
        subscriber.put(seq)
    assert [b.seq0 for b in feed.drain()] == [0, 1, 2]
    assert feed.drain() == []


def test_after_a_new_want_the_old_subscription_is_not_drained() -> None:
    # the old session reconnects to the restarted vehicle by itself; its samples must not join the new boot's stream
    feed, old = _feed_subscribed((1, 0))
    old.put(40_000)
    feed.want(7, ENDPOINT, (2, 0))  # the vehicle restarted: subscribe anew
    old.put(3)
    assert feed.drain() == []
    new = FakeSubscriber()
    feed._subscribers, feed._installed = [(Kind.WRENCH, new)], (7, ENDPOINT, (2, 0))
    new.put(9)
    assert [b.seq0 for b in feed.drain()] == [9]
