"""uavm_sitl.transport.zenoh_limits and where they are applied: zenoh accepts them, the vehicle and the router carry them."""

from __future__ import annotations

import json

import pytest
import zenoh

from firmware_sim.io.node import config_from_args
from firmware_sim.io.zenoh_publisher import ZenohSettings, _config, check_settings
from uavm_sitl.contracts.errors import UavmError
from uavm_sitl.transport.router import router_settings
from uavm_sitl.transport.zenoh_limits import (
    ACCEPT_PENDING,
    ACCEPT_TIMEOUT_MS,
    BLOCK_CLOSE_S,
    listener_entries,
    nested,
    queue_entries,
)
from uavm_sitl.transport.zenoh_security import apply, parse_access

ACCESS = "vehicle: {user: v, password: pv}\nsubscribers: [{user: g, password: pg}]\n"


def test_zenoh_accepts_the_entries() -> None:
    conf = apply(zenoh.Config(), {**listener_entries(), **queue_entries(60.0)})
    unicast = json.loads(conf.get_json("transport/unicast"))
    assert (unicast["accept_pending"], unicast["accept_timeout"]) == (ACCEPT_PENDING, ACCEPT_TIMEOUT_MS)
    queue = json.loads(conf.get_json("transport/link/tx/queue/congestion_control"))
    assert queue["drop"]["wait_before_drop"] == 0 and queue["block"]["wait_before_close"] == 60_000_000
    assert "transport/link/tx/queue/congestion_control/block/wait_before_close" not in queue_entries()


def test_nested_sets_paths_and_keeps_siblings() -> None:
    settings = {"transport": {"auth": {"usrpwd": {"user": "u"}}}}
    assert nested(settings, {"transport/unicast/accept_pending": 5, "mode": "router"}) == {
        "transport": {"auth": {"usrpwd": {"user": "u"}}, "unicast": {"accept_pending": 5}}, "mode": "router"}


@pytest.mark.parametrize("access", [None, ACCESS], ids=["open", "auth"])
def test_the_router_carries_the_limits(access: str | None) -> None:
    settings = router_settings("tcp/127.0.0.1:7447", None if access is None else parse_access(access), [1], "/tmp/d")
    conf = zenoh.Config.from_json5(json.dumps(settings))
    assert json.loads(conf.get_json("transport/unicast/accept_pending")) == ACCEPT_PENDING
    assert json.loads(conf.get_json("transport/link/tx/queue/congestion_control/drop/wait_before_drop")) == 0
    # forwarding a BLOCK put waits as long as the vehicle's own put (zenoh's 5 s closed a stalled subscriber's link)
    assert json.loads(conf.get_json("transport/link/tx/queue/congestion_control/block/wait_before_close")) == BLOCK_CLOSE_S * 1e6
    if access is not None:
        assert json.loads(conf.get_json("transport/auth/usrpwd/dictionary_file")) == "/tmp/d"


@pytest.mark.parametrize(("mode", "listens"), [("peer", True), ("client", False)])
def test_the_vehicle_session_carries_them_and_listener_limits_when_it_listens(mode: str, listens: bool) -> None:
    settings = ZenohSettings(mode, connect="tcp/127.0.0.1:7447")  # type: ignore[arg-type]
    conf = _config(zenoh, settings, "tcp/127.0.0.1:0" if listens else None)
    pending = json.loads(conf.get_json("transport/unicast/accept_pending"))
    assert (pending == ACCEPT_PENDING) is listens
    assert json.loads(conf.get_json("transport/link/tx/queue/congestion_control/drop/wait_before_drop")) == 0


def test_delivery_is_drop_unless_block_is_asked_for() -> None:
    assert config_from_args([]).zenoh.delivery == "drop"
    assert config_from_args(["--zenoh-delivery", "block"]).zenoh.delivery == "block"
    assert check_settings("client", connect="tcp/127.0.0.1:7447", delivery="block").delivery == "block"
    with pytest.raises(UavmError, match="--zenoh-delivery must be one of drop, block"):
        check_settings("peer", delivery="sometimes")
    with pytest.raises(UavmError, match="--zenoh-delivery needs --zenoh-mode peer or client"):
        check_settings("off", delivery="drop")
