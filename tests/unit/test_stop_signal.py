"""SIGTERM/SIGINT reach firmware-sim's stop flag even while the node is still being built."""

from __future__ import annotations

import os
import signal
from collections.abc import Iterator
from types import SimpleNamespace

import pytest

from firmware_sim.io.node import _StopSignal


@pytest.fixture
def restored_handlers() -> Iterator[None]:
    saved = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    yield
    for sig, handler in saved.items():
        signal.signal(sig, handler)


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_before_the_node_exists_stops_it_once_attached(restored_handlers: None, signum: int) -> None:
    stop = _StopSignal()
    os.kill(os.getpid(), signum)  # delivered to the main thread before kill() returns to Python code
    node = SimpleNamespace(stop_requested=False)
    stop.attach(node)  # type: ignore[arg-type]
    assert node.stop_requested


def test_a_signal_after_attaching_stops_the_node(restored_handlers: None) -> None:
    stop = _StopSignal()
    node = SimpleNamespace(stop_requested=False)
    stop.attach(node)  # type: ignore[arg-type]
    assert not node.stop_requested
    os.kill(os.getpid(), signal.SIGTERM)
    assert node.stop_requested
