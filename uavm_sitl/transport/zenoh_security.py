"""Zenoh access control for a vehicle's telemetry: who may subscribe to ``uavm/<sysid>/**``, and nobody else may publish.

Built on zenoh 1.x user/password authentication (``transport/auth/usrpwd``) and
its ``access_control`` block (rules, subjects, policies; ``default_permission``
deny). Everything here but :func:`private_dictionary` and :func:`apply` is pure.

Files (YAML; JSON is YAML too). The vehicle's **access file**
(``firmware-sim --zenoh-auth FILE``)::

    vehicle:                # optional in peer mode; required with --zenoh-mode client
      user: vehicle1        # what the vehicle presents to a router
      password: "..."
    subscribers:            # who may subscribe to uavm/<sysid>/** (and do nothing else)
      - user: ground
        password: "..."
      - user: recorder
        password: "..."

A subscriber's **credentials file** (``uavm-gcs ... --zenoh-auth FILE``,
``zenoh_client.open_session(..., credentials=...)``)::

    user: ground
    password: "..."

A file that is missing, not YAML (truncated), of the wrong shape or types, with
unknown keys, duplicate or malformed user names or empty passwords is refused
with one :class:`~uavm_sitl.contracts.errors.UavmError` line ``FILE:LINE: reason``. No
message, ``repr`` or log line ever shows a password.

What zenoh enforces (zenoh 1.10, measured in ``tests/sitl/test_zenoh_access.py``):

- **Peer mode** (the vehicle listens, subscribers connect to it): the vehicle's
  session holds the subscribers' user/password dictionary, so a connection
  without credentials or with a wrong password is refused during zenoh's
  handshake (no session at all: it receives nothing). :func:`vehicle_acl`
  then lets an authenticated subscriber declare subscribers on, and receive
  the vehicle's puts (egress) under, ``uavm/<sysid>/**``; every other message
  of every remote (its puts, deletes, queries, queryables, liveliness) is
  denied. A peer does not forward other peers' puts anyway; the ACL is the
  second wall. Gossip scouting is switched off so that the vehicle brokers no
  peer-to-peer connections between its subscribers.
- **Client mode** (through a router): the vehicle only presents its
  credentials; the router enforces. :func:`router_config` is the router's
  configuration: the dictionary of the vehicle and the subscribers, and an ACL
  that accepts puts under ``uavm/<sysid>/**`` only from the vehicle's user and
  delivers them only to the subscribers' users.
- Not enforced by user/password: confidentiality (the traffic is plain TCP;
  use ``tls/`` endpoints for a network) and the vehicle's identity to a
  subscriber (usrpwd authenticates the connecting side only; TLS with the
  vehicle's certificate would).

Interface: :class:`Credentials`, :class:`VehicleAccess`, :func:`load_access`,
:func:`load_credentials`, :func:`credentials_argument`, :func:`parse_access`, :func:`parse_credentials`,
:func:`vehicle_acl`, :func:`router_acl`, :func:`vehicle_entries`,
:func:`subscriber_entries`, :func:`router_config`, :func:`dictionary_text`,
:func:`private_dictionary`, :func:`apply`.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import shutil
import tempfile
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from uavm_sitl.contracts.errors import UavmError
from uavm_sitl.contracts.files import ACCESS_FILE_BYTES, FileLimitError, compose_yaml, read_capped
from uavm_sitl.contracts.protocol.zenoh_schema import vehicle_keys
from uavm_sitl.contracts.yaml_faults import yaml_fault

__all__ = [
    "Credentials",
    "VehicleAccess",
    "apply",
    "credentials_argument",
    "dictionary_text",
    "load_access",
    "load_credentials",
    "parse_access",
    "parse_credentials",
    "private_dictionary",
    "router_acl",
    "router_config",
    "subscriber_entries",
    "vehicle_acl",
    "vehicle_entries",
]

#: User names: what zenoh's dictionary file (``user:password`` lines) and the ACL's usernames can hold safely.
USER_PATTERN = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.@-]{0,63}$")
MAX_PASSWORD_CHARS = 256
_CREDENTIAL_KEYS = ("user", "password")
_ACCESS_KEYS = ("vehicle", "subscribers")


@dataclass(frozen=True)
class Credentials:
    """One zenoh user and its password (never shown by ``repr``)."""

    user: str
    password: str = field(repr=False)


@dataclass(frozen=True)
class VehicleAccess:
    """A vehicle's access file: its own credentials (or None) and the users that may subscribe."""

    subscribers: tuple[Credentials, ...]
    vehicle: Credentials | None = None
    source: str = ""  # the file it came from, for messages

    @property
    def subscriber_users(self) -> tuple[str, ...]:
        return tuple(c.user for c in self.subscribers)

    @property
    def users(self) -> tuple[Credentials, ...]:
        """Everyone the file names: the vehicle (if given), then the subscribers (a router's dictionary)."""
        return self.subscribers if self.vehicle is None else (self.vehicle, *self.subscribers)


# --- files ---------------------------------------------------------------------------------
class _Where:
    """``FILE:LINE: reason`` messages for the nodes of one YAML document."""

    def __init__(self, source: str) -> None:
        self.source = source

    def error(self, node: yaml.Node | None, reason: str) -> UavmError:
        line = "" if node is None else f":{node.start_mark.line + 1}"
        return UavmError(f"{self.source}{line}: {reason}")


def _compose(text: str, where: _Where) -> yaml.Node:
    try:
        node = compose_yaml(text)
    except yaml.YAMLError as exc:  # one line, also for a NUL or another control character
        line, reason = yaml_fault(exc, text)
        raise UavmError(f"{where.source}{line}: not valid YAML ({reason})") from None
    except FileLimitError as exc:
        raise UavmError(f"{where.source}:{exc.line}: {exc.reason}") from None
    if node is None:
        raise UavmError(f"{where.source}: the file is empty")
    return node


def _mapping(node: yaml.Node, where: _Where, what: str, allowed: tuple[str, ...]) -> dict[str, tuple[yaml.Node, yaml.Node]]:
    """{key: (key node, value node)} of a mapping with keys among ``allowed`` (unknown or repeated keys refused)."""
    if not isinstance(node, yaml.MappingNode):
        raise where.error(node, f"{what} must be a mapping with keys {', '.join(allowed)}")
    out: dict[str, tuple[yaml.Node, yaml.Node]] = {}
    for key_node, value_node in node.value:
        key = key_node.value if isinstance(key_node, yaml.ScalarNode) else None
        if key not in allowed:
            raise where.error(key_node, f"unknown key {key!r} in {what} (allowed: {', '.join(allowed)})")
        if key in out:
            raise where.error(key_node, f"key {key!r} appears twice in {what}")
        out[key] = (key_node, value_node)
    return out


def _string(node: yaml.Node, where: _Where, what: str) -> str:
    if not isinstance(node, yaml.ScalarNode) or node.tag != "tag:yaml.org,2002:str":
        raise where.error(node, f"{what} must be a string (quote it)")
    return str(node.value)


def _credentials(node: yaml.Node, where: _Where, what: str) -> Credentials:
    entries = _mapping(node, where, what, _CREDENTIAL_KEYS)
    for key in _CREDENTIAL_KEYS:
        if key not in entries:
            raise where.error(node, f"{what} has no {key!r}")
    user_node, password_node = entries["user"][1], entries["password"][1]
    user = _string(user_node, where, f"{what}: user")
    if not USER_PATTERN.match(user):
        raise where.error(user_node, f"{what}: user {user!r} must be 1-64 letters, digits or _.@- (starting with a letter or digit)")
    password = _string(password_node, where, f"{what}: password")
    _check_password(password, lambda reason: where.error(password_node, f"{what}: password of {user!r} {reason}"))
    return Credentials(user, password)


def _check_password(password: str, error: Any) -> None:
    """Refuse what zenoh's ``user:password`` dictionary lines cannot carry (the reason never quotes the password)."""
    if not password:
        raise error("is empty")
    if len(password) > MAX_PASSWORD_CHARS:
        raise error(f"is longer than {MAX_PASSWORD_CHARS} characters")
    if password != password.strip():
        raise error("starts or ends with white space")
    if any(ord(c) < 0x20 or ord(c) == 0x7F for c in password):
        raise error("contains control characters")


def parse_credentials(text: str, source: str = "<credentials>") -> Credentials:
    """A subscriber's credentials from the text of a credentials file; UavmError ``SOURCE:LINE: reason``."""
    where = _Where(source)
    node = _compose(text, where)
    if isinstance(node, yaml.MappingNode) and any(getattr(k, "value", None) == "subscribers" for k, _ in node.value):
        raise where.error(node, "this is a vehicle's access file (firmware-sim --zenoh-auth); "
                                "a subscriber needs a credentials file with user and password")  # fmt: skip
    return _credentials(node, where, "the credentials file")


def parse_access(text: str, source: str = "<access>") -> VehicleAccess:
    """A vehicle's access file from its text; UavmError ``SOURCE:LINE: reason``."""
    where = _Where(source)
    node = _compose(text, where)
    entries = _mapping(node, where, "the access file", _ACCESS_KEYS)
    if "subscribers" not in entries:
        raise where.error(node, "the access file has no 'subscribers' (the users that may subscribe)")
    list_node = entries["subscribers"][1]
    if not isinstance(list_node, yaml.SequenceNode) or not list_node.value:
        raise where.error(list_node, "'subscribers' must be a non-empty list of {user, password}")
    subscribers = tuple(_credentials(item, where, f"subscriber {i + 1}") for i, item in enumerate(list_node.value))
    seen: set[str] = set()
    for item, credentials in zip(list_node.value, subscribers, strict=True):
        if credentials.user in seen:
            raise where.error(item, f"subscriber {credentials.user!r} appears twice")
        seen.add(credentials.user)
    vehicle = None
    if "vehicle" in entries:
        vehicle = _credentials(entries["vehicle"][1], where, "'vehicle'")
        if vehicle.user in seen:
            raise where.error(entries["vehicle"][1], f"the vehicle's user {vehicle.user!r} is also a subscriber; give it its own")
    return VehicleAccess(subscribers, vehicle, source)


def _read(path: Path, option: str) -> str:
    try:
        raw = read_capped(path, ACCESS_FILE_BYTES, "an access or credentials file")
    except OSError as exc:
        raise UavmError(f"{option} {path}: cannot read it ({exc.strerror or exc.__class__.__name__})".lstrip()) from None
    except FileLimitError as exc:
        raise UavmError(f"{option} {path}: {exc.reason}".lstrip()) from None
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise UavmError(f"{option} {path}: not UTF-8 text".lstrip()) from None


def load_access(path: Path, option: str = "--zenoh-auth") -> VehicleAccess:
    """The vehicle's access file at ``path`` (see the module docstring); UavmError ``FILE:LINE: reason``."""
    return parse_access(_read(path, option), f"{option} {path}".lstrip())


def load_credentials(path: Path, option: str = "--zenoh-auth") -> Credentials:
    """A subscriber's credentials file at ``path``; UavmError ``FILE:LINE: reason``."""
    return parse_credentials(_read(path, option), f"{option} {path}".lstrip())


def credentials_argument(text: str) -> Credentials:
    """argparse ``type=`` for a subscriber's ``--zenoh-auth FILE``: the credentials, or a one-line usage error."""
    import argparse

    try:
        return load_credentials(Path(text), option="")
    except UavmError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


# --- configuration (pure) ------------------------------------------------------------------
def _rule(rule_id: str, flow: str, message: str, keys: list[str]) -> dict[str, Any]:
    return {"id": rule_id, "permission": "allow", "flows": [flow], "messages": [message], "key_exprs": keys}


def vehicle_acl(sysid: int, subscribers: Iterable[str]) -> dict[str, Any]:
    """The vehicle peer's ``access_control`` block: ``subscribers`` may subscribe to uavm/<sysid>/**, nothing else is allowed.

    Rules are seen from the vehicle: *ingress* is what a remote sends it, *egress*
    what it sends a remote. Allowed: ingress declare_subscriber and egress put on
    uavm/<sysid>/** for the subscribers' users. Everything else (any remote's put,
    delete, query, reply, queryable, liveliness) falls to ``default_permission`` deny.
    """
    keys = [vehicle_keys(sysid)]
    users = sorted(set(subscribers))
    if not users:
        raise UavmError("an access control list needs at least one subscriber")
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": [
            _rule("subscribe", "ingress", "declare_subscriber", keys),
            _rule("receive", "egress", "put", keys),
        ],
        "subjects": [{"id": "subscribers", "usernames": users}],
        "policies": [{"id": "subscribers", "rules": ["subscribe", "receive"], "subjects": ["subscribers"]}],
    }


def _keys(sysids: int | Iterable[int]) -> list[str]:
    return [vehicle_keys(sysids)] if isinstance(sysids, int) else [vehicle_keys(s) for s in sysids]


def router_acl(sysids: int | Iterable[int], access: VehicleAccess) -> dict[str, Any]:
    """A router's ``access_control`` block: only the vehicle's user puts under uavm/<sysid>/**, only the subscribers receive.

    ``sysids``: the vehicle's system id (or several, when it is not known in advance: the
    vehicle's user may then publish under each of them).

    Seen from the router: the vehicle's face may send puts (ingress) and be told of
    subscribers (egress declare_subscriber, so that its publishers match); a
    subscriber's face may declare subscribers (ingress) and be sent puts (egress).
    """
    if access.vehicle is None:
        raise UavmError(f"{access.source or 'the access file'}: a router needs the vehicle's credentials ('vehicle: {{user, password}}')")
    keys = _keys(sysids)
    if not keys:
        raise UavmError("a router's access control needs at least one system id")
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": [
            _rule("publish", "ingress", "put", keys),
            _rule("matching", "egress", "declare_subscriber", keys),
            _rule("subscribe", "ingress", "declare_subscriber", keys),
            _rule("receive", "egress", "put", keys),
        ],
        "subjects": [
            {"id": "vehicle", "usernames": [access.vehicle.user]},
            {"id": "subscribers", "usernames": sorted(access.subscriber_users)},
        ],
        "policies": [
            {"id": "vehicle", "rules": ["publish", "matching"], "subjects": ["vehicle"]},
            {"id": "subscribers", "rules": ["subscribe", "receive"], "subjects": ["subscribers"]},
        ],
    }


def dictionary_text(users: Iterable[Credentials]) -> str:
    """zenoh's user/password dictionary file: one ``user:password`` line each (zenoh splits at the first colon)."""
    return "".join(f"{c.user}:{c.password}\n" for c in users)


def _credential_entries(credentials: Credentials) -> dict[str, Any]:
    return {"transport/auth/usrpwd/user": credentials.user, "transport/auth/usrpwd/password": credentials.password}


def vehicle_entries(sysid: int, access: VehicleAccess, mode: str, dictionary_file: str | None) -> dict[str, Any]:
    """Config path -> value for the vehicle's session (``apply`` them to a zenoh.Config).

    ``peer``: the subscribers' dictionary (``dictionary_file``, see :func:`private_dictionary`),
    :func:`vehicle_acl`, no gossip; the vehicle's own credentials when it has some.
    ``client``: the vehicle's credentials only (the router enforces, :func:`router_config`).
    """
    entries: dict[str, Any] = {} if access.vehicle is None else _credential_entries(access.vehicle)
    if mode == "client":
        if access.vehicle is None:
            raise UavmError(f"{access.source or 'the access file'}: --zenoh-mode client needs the vehicle's "
                            "credentials ('vehicle: {user, password}') to present to the router")  # fmt: skip
        return entries
    if mode != "peer":
        raise UavmError(f"zenoh access control needs --zenoh-mode peer or client, not {mode}")
    if dictionary_file is None:
        raise UavmError("a vehicle peer with access control needs its dictionary file")
    entries["transport/auth/usrpwd/dictionary_file"] = dictionary_file
    entries["access_control"] = vehicle_acl(sysid, access.subscriber_users)
    entries["scouting/gossip/enabled"] = False  # tell no subscriber where the others are
    return entries


def subscriber_entries(credentials: Credentials | None) -> dict[str, Any]:
    """Config path -> value for a subscriber's session (empty without credentials)."""
    return {} if credentials is None else _credential_entries(credentials)


def router_config(sysids: int | Iterable[int], access: VehicleAccess, listen: str, dictionary_file: str) -> dict[str, Any]:
    """A whole router configuration (zenohd's JSON5, or ``zenoh.Config.from_json5``) guarding vehicle ``sysids``.

    ``dictionary_file`` must hold :func:`dictionary_text` of the vehicle and every
    subscriber; the router listens on ``listen`` and scouts nothing.
    """
    return {
        "mode": "router",
        "listen": {"endpoints": [listen]},
        "connect": {"endpoints": []},
        "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False}},
        "transport": {"auth": {"usrpwd": {"dictionary_file": dictionary_file}}},
        "access_control": router_acl(sysids, access),
    }


# --- I/O -----------------------------------------------------------------------------------
def apply(conf: Any, entries: Mapping[str, Any]) -> Any:
    """Insert ``entries`` (path -> JSON value) into the zenoh.Config ``conf``; UavmError if zenoh refuses one."""
    for path, value in entries.items():
        try:
            conf.insert_json5(path, json.dumps(value))
        except Exception as exc:
            raise UavmError(f"zenoh refused the configuration entry {path} ({exc.__class__.__name__})") from None
    return conf


@contextlib.contextmanager
def private_dictionary(users: Iterable[Credentials]) -> Iterator[str]:
    """A dictionary file readable only by this user, for as long as zenoh opens the session; removed afterwards.

    zenoh reads the file when the session opens, so it exists only for that moment.
    """
    folder = tempfile.mkdtemp(prefix="uavm-zenoh-")  # mode 0700
    path = os.path.join(folder, "dictionary")
    try:
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(dictionary_text(users))
        yield path
    finally:
        shutil.rmtree(folder, ignore_errors=True)
