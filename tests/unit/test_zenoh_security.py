"""uavm_sitl.transport.zenoh_security: access and credentials files, the ACL and config builders (no network)."""

from __future__ import annotations

import json
import os
import stat
from pathlib import Path

import pytest
import zenoh

from firmware_sim.io.node import config_from_args
from firmware_sim.io.zenoh_publisher import check_settings
from uavm_sitl.contracts.errors import UavmError
from uavm_sitl.transport.zenoh_security import (
    Credentials,
    apply,
    dictionary_text,
    load_access,
    load_credentials,
    parse_access,
    parse_credentials,
    private_dictionary,
    router_acl,
    router_config,
    subscriber_entries,
    vehicle_acl,
    vehicle_entries,
)

SECRET = "s3cret-Pa55"
GOOD = f"""\
vehicle:
  user: vehicle1
  password: "{SECRET}v"
subscribers:
  - user: ground
    password: "{SECRET}"
  - user: recorder
    password: "a:b c"
"""


def test_parse_access() -> None:
    access = parse_access(GOOD, "f.yaml")
    assert access.vehicle == Credentials("vehicle1", SECRET + "v")
    assert access.subscriber_users == ("ground", "recorder")
    assert access.subscribers[1].password == "a:b c"
    assert SECRET not in repr(access) and SECRET not in repr(access.subscribers[0])


def test_vehicle_is_optional() -> None:
    access = parse_access("subscribers: [{user: ground, password: pw}]")
    assert access.vehicle is None


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("", "the file is empty"),
        ("subscribers:\n  - {user: ground, password: 'unterminated\n", "not valid YAML"),
        ("subscribers: [{user: ground, password: pw}\n", "not valid YAML"),
        ("- a\n- b\n", "must be a mapping"),
        ("subscribers: []\n", "non-empty list"),
        ("subscribers: {ground: pw}\n", "non-empty list"),
        ("vehicle: {user: v, password: p}\n", "no 'subscribers'"),
        ("subscribers: [{user: g, password: p}]\nextra: 1\n", "unknown key 'extra'"),
        ("subscribers: [{user: g, password: p, role: admin}]\n", "unknown key 'role'"),
        ("subscribers: [{user: g}]\n", "has no 'password'"),
        ("subscribers: [{password: p}]\n", "has no 'user'"),
        ("subscribers: [{user: g, password: 1234}]\n", "must be a string"),
        ("subscribers: [{user: g, password: [p]}]\n", "must be a string"),
        ("subscribers: [{user: 7, password: p}]\n", "must be a string"),
        ("subscribers: [{user: 'a:b', password: p}]\n", "letters, digits"),
        ("subscribers: [{user: '', password: p}]\n", "letters, digits"),
        ("subscribers: [{user: g, password: ''}]\n", "is empty"),
        ("subscribers: [{user: g, password: ' p'}]\n", "white space"),
        ("subscribers: [{user: g, password: \"p\\n\"}]\n", "white space"),
        ("subscribers: [{user: g, password: \"p\\tq\"}]\n", "control characters"),
        ("subscribers: [{user: g, password: " + "x" * 300 + "}]\n", "longer than"),
        ("subscribers:\n  - {user: g, password: p}\n  - {user: g, password: q}\n", "appears twice"),
        ("vehicle: {user: g, password: v}\nsubscribers: [{user: g, password: p}]\n", "also a subscriber"),
        ("subscribers: [{user: g, password: p}]\nsubscribers: [{user: h, password: p}]\n", "appears twice"),
        ("subscribers:\n  - {user: g, password: p\x00q}\n", r"^--zenoh-auth a.yaml:2: .*character 0x0000"),
    ],
)
def test_bad_access_files(text: str, message: str) -> None:
    with pytest.raises(UavmError, match=message) as info:
        parse_access(text, "--zenoh-auth a.yaml")
    assert str(info.value).startswith("--zenoh-auth a.yaml")
    assert "\n" not in str(info.value)


def test_errors_name_the_line_and_never_the_password() -> None:
    text = "subscribers:\n  - user: ground\n    password: ' secret-with-space'\n"
    with pytest.raises(UavmError) as info:
        parse_access(text, "a.yaml")
    assert str(info.value).startswith("a.yaml:3: ")
    assert "secret" not in str(info.value)
    with pytest.raises(UavmError, match=r"^a.yaml:2: unknown key 'extra'"):
        parse_access("subscribers: [{user: g, password: p}]\nextra: 1\n", "a.yaml")


def test_load_access_missing_and_binary(tmp_path: Path) -> None:
    with pytest.raises(UavmError, match=r"--zenoh-auth .*nope.yaml: cannot read it"):
        load_access(tmp_path / "nope.yaml")
    (tmp_path / "bin").write_bytes(b"\xff\xfe\x00")
    with pytest.raises(UavmError, match="not UTF-8"):
        load_access(tmp_path / "bin")


def test_credentials_file(tmp_path: Path) -> None:
    path = tmp_path / "c.yaml"
    path.write_text(f"user: ground\npassword: '{SECRET}'\n")
    assert load_credentials(path) == Credentials("ground", SECRET)
    with pytest.raises(UavmError, match="vehicle's access file"):
        parse_credentials(GOOD)
    with pytest.raises(UavmError, match="unknown key 'subscriber'"):
        parse_credentials("user: g\npassword: p\nsubscriber: x\n")
    with pytest.raises(UavmError, match="has no 'password'"):
        parse_credentials("user: g\n")


def test_vehicle_acl_allows_only_subscribing() -> None:
    acl = vehicle_acl(3, ["recorder", "ground", "ground"])
    assert acl["enabled"] is True and acl["default_permission"] == "deny"
    rules = {r["id"]: r for r in acl["rules"]}
    assert {(r["flows"][0], r["messages"][0]) for r in rules.values()} == {
        ("ingress", "declare_subscriber"), ("egress", "put")}  # fmt: skip
    assert all(r["key_exprs"] == ["uavm/3/**"] and r["permission"] == "allow" for r in rules.values())
    assert acl["subjects"] == [{"id": "subscribers", "usernames": ["ground", "recorder"]}]
    assert acl["policies"][0]["rules"] == ["subscribe", "receive"]
    with pytest.raises(UavmError):
        vehicle_acl(3, [])
    with pytest.raises(UavmError):
        vehicle_acl(0, ["ground"])


def test_router_acl_only_the_vehicle_publishes() -> None:
    access = parse_access(GOOD)
    acl = router_acl(7, access)
    by_id = {r["id"]: r for r in acl["rules"]}
    policies = {p["id"]: p for p in acl["policies"]}
    assert by_id["publish"]["flows"] == ["ingress"] and by_id["publish"]["messages"] == ["put"]
    assert "publish" in policies["vehicle"]["rules"] and "publish" not in policies["subscribers"]["rules"]
    assert {s["id"]: s["usernames"] for s in acl["subjects"]} == {"vehicle": ["vehicle1"], "subscribers": ["ground", "recorder"]}
    assert router_acl([1, 2], access)["rules"][0]["key_exprs"] == ["uavm/1/**", "uavm/2/**"]
    with pytest.raises(UavmError, match="vehicle's credentials"):
        router_acl(7, parse_access("subscribers: [{user: g, password: p}]"))


def test_configs_are_accepted_by_zenoh() -> None:
    """zenoh validates every entry when it is inserted (unknown fields and message kinds are refused)."""
    access = parse_access(GOOD)
    conf = apply(zenoh.Config(), vehicle_entries(1, access, "peer", "/tmp/dictionary"))
    assert json.loads(conf.get_json("access_control"))["default_permission"] == "deny"
    assert json.loads(conf.get_json("scouting/gossip/enabled")) is False
    client = vehicle_entries(1, access, "client", None)
    assert set(client) == {"transport/auth/usrpwd/user", "transport/auth/usrpwd/password"}
    apply(zenoh.Config(), client)
    apply(zenoh.Config(), subscriber_entries(access.subscribers[0]))
    assert subscriber_entries(None) == {}
    zenoh.Config.from_json5(json.dumps(router_config(1, access, "tcp/127.0.0.1:7447", "/tmp/dictionary")))
    with pytest.raises(UavmError, match="refused the configuration entry"):
        apply(zenoh.Config(), {"access_control": {"enabled": True, "bogus": 1}})


def test_vehicle_entries_errors() -> None:
    no_vehicle = parse_access("subscribers: [{user: g, password: p}]")
    with pytest.raises(UavmError, match="client needs the vehicle's credentials"):
        vehicle_entries(1, no_vehicle, "client", None)
    with pytest.raises(UavmError):
        vehicle_entries(1, no_vehicle, "off", None)


def test_private_dictionary() -> None:
    users = parse_access(GOOD).subscribers
    assert dictionary_text(users) == f"ground:{SECRET}\nrecorder:a:b c\n"
    with private_dictionary(users) as path:
        assert Path(path).read_text() == dictionary_text(users)
        assert stat.S_IMODE(os.stat(path).st_mode) == 0o600
        assert stat.S_IMODE(os.stat(os.path.dirname(path)).st_mode) == 0o700
    assert not os.path.exists(path) and not os.path.exists(os.path.dirname(path))


def test_check_settings(tmp_path: Path) -> None:
    path = tmp_path / "a.yaml"
    path.write_text(GOOD)
    settings = check_settings("peer", None, None, path)
    assert settings.access is not None and SECRET not in repr(settings)
    assert check_settings("client", None, "tcp/127.0.0.1:7447", path).access is not None
    with pytest.raises(UavmError, match="not off"):
        check_settings("off", None, None, path)
    with pytest.raises(UavmError, match="use --zenoh-mode client"):
        check_settings("peer", None, "tcp/127.0.0.1:7447", path)
    path.write_text("subscribers: [{user: g, password: p}]\n")
    with pytest.raises(UavmError, match="client needs the vehicle's credentials"):
        check_settings("client", None, "tcp/127.0.0.1:7447", path)


def test_firmware_sim_refuses_a_bad_file_before_anything_binds(tmp_path: Path) -> None:
    path = tmp_path / "a.yaml"
    path.write_text("subscribers: [{user: g, password: 12}]\n")
    with pytest.raises(UavmError, match=r"^--zenoh-auth .*a.yaml:1: subscriber 1: password must be a string"):
        config_from_args(["--zenoh-auth", str(path)])


def test_gcs_refuses_a_bad_credentials_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from gcs.cli import main

    path = tmp_path / "c.yaml"
    path.write_text(GOOD)  # a vehicle's access file, not a subscriber's credentials
    with pytest.raises(SystemExit) as info:
        main(["status", "--zenoh-auth", str(path)])
    assert info.value.code == 2
    err = capsys.readouterr().err.strip()
    assert "vehicle's access file" in err and "\n" not in err and SECRET not in err
