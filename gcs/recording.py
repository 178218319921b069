"""The flight-recording format of ``uavm-gcs record``: an MCAP file with everything and a standard tlog beside it.

### Recording layout

`uavm-gcs record --out flight.mcap` writes two files side by side:

- **`flight.tlog`**: every MAVLink frame received, byte for byte as it came
  off the link, each prefixed by an 8-byte big-endian timestamp in
  microseconds of **wall-clock** time since the Unix epoch (pymavlink's and
  MAVProxy's tlog format). `mavutil.mavlink_connection("flight.tlog")` and
  `mavlogdump.py flight.tlog` read it. The `UAVM_*` messages decode with the
  project's dialect (`mavutil.set_dialect(
  uavm_sitl.contracts.protocol.dialect.install_for_mavutil())` before opening it);
  without it (plain `mavlogdump.py`) they show as `UNKNOWN_56001` & co.
- **`flight.mcap`**: the same MAVLink messages and every Zenoh sample, as
  JSON messages with JSON Schemas (message encoding `json`, schema encoding
  `jsonschema`), zstd-compressed chunks. Foxglove opens it directly; so do
  the `mcap` CLI and the `mcap` Python package.

MCAP topics:

| topic | one message per | content |
| --- | --- | --- |
| `/mavlink/<MSGNAME>` (e.g. `/mavlink/ATTITUDE`, `/mavlink/UAVM_EE_STATE`) | MAVLink message received | the message's fields under their MAVLink names and units (NED/FRD as on the wire; `UAVM_*` poses in {f} FLU), char arrays as strings, NaN/Inf as `null`, plus `mavlink_header` {`system_id`, `component_id`, `sequence`, `message_id`} |
| `uavm/<sysid>/arm/wrench` | control step | `seq`, `step`, `t` (s), `force` {x, y, z} (N) and `torque` {x, y, z} (N m): the environment's wrench on the end-effector, {g} ENU |
| `uavm/<sysid>/arm/command_wrench` | control step | the same fields: eta_m of eq. (26) without g_m, {f} FLU |
| `uavm/<sysid>/passivity` | control step | `seq`, `step`, `t`, `E_obs_z`, `E_obs_w` (J), `D_z_pc` (N s/m), `D_w_pc` (N m s/rad), `port_energy_th`, `port_energy_uav`, `port_energy_m`, `port_energy_m_spring_damper` (J), `pc_z_active`, `pc_w_active` (bool) |
| `uavm/<sysid>/state` | control step | `seq`, `step`, `t`, then `truth` and `estimate`, each {`r_f` {x, y, z} (m, {g} ENU), `quaternion` {x, y, z, w} (gR_f), `v_g` {x, y, z} (m/s, {g}), `w_f` {x, y, z} (rad/s, {f} FLU), `q_m` [6] (rad)}: the plant's truth and the controllers' estimate |
| `/tf` | 20 ms of simulation time (from `state`) | `foxglove.FrameTransforms`: `fuselage` in `world` ({g} ENU) and every link in its parent at the truth's q_m |
| `/scene` | first `/tf`, then every 1 s | `foxglove.SceneUpdate`: the URDF's visual primitives, one entity per link in its frame (:mod:`gcs.view.foxglove`) |

The Zenoh topics carry the key expressions and fields of
`uavm_sitl.contracts.protocol.zenoh_schema` (see its schema); each topic's JSON Schema
gives units and frames in its descriptions.

Times, in nanoseconds:

- **`log_time` is simulation time**: a Zenoh sample's `t`, a MAVLink
  message's `time_boot_ms` (messages without one get the latest
  `time_boot_ms` of the vehicle, 0 before the first). Foxglove's timeline is
  therefore simulation time (shown as a date just after 1970-01-01 00:00:00),
  and a flight at `--speed 10` reads exactly like one at 1x. When the vehicle restarts (its clock goes back, or a Zenoh
  sequence number does) a new **run** begins, and its log time continues
  1 s after the latest log time of the previous run, so the timeline never
  goes back. Run r's offset is in the metadata record `uavm.run`;
  `read_recording` undoes it (`RecordedMessage.sim_time_s`).
- **`publish_time` is wall-clock time** (Unix epoch) at which the recorder
  received the message.

Metadata records: `uavm.recording` (format `uavm-recording/1`, the link, the
tlog's name, what the times mean), one `uavm.run` per vehicle run (`run`,
`offset_ns`, `sysid`, `zenoh`, wall-clock start), and `uavm.summary` at the
end: the recorder's final summary as JSON values (simulated seconds, runs,
MAVLink messages, and per Zenoh key the samples, the samples `dropped` (gaps
in the sequence numbers), the samples zenoh skipped while settling a new
subscription (`join_skipped`) and the sequence number each run was joined at).

Crash safety: both files are flushed about every second of wall time (the
MCAP by closing its current chunk). Ctrl-C or SIGTERM finish both files
(the MCAP gets its summary and footer). After a `kill -9` the tlog is
readable up to the last flush and the MCAP up to its last complete chunk:
`gcs.recording.read_recording(path)` reads such a file sequentially (it has
no footer or index) and says it was truncated; `uavm-sitl report` takes it, and
`uavm-gcs recover` (:mod:`gcs.recover`) rewrites it as a complete, indexed file
for the readers that need the footer (``mcap``'s indexed reader, Foxglove's seeking).

### Interface

- :class:`RecordingWriter` -- the two files (``mavlink``, ``zenoh``, ``flush``, ``close``);
- :class:`Timeline`, :class:`MavlinkClock`, :class:`SeqTracker` -- log time
  across vehicle runs and dropped Zenoh samples (pure);
- :func:`mavlink_document`, :func:`mavlink_schema`, :func:`zenoh_json`,
  :func:`zenoh_schema` -- the JSON of the messages (pure);
- :func:`tlog_record` -- one tlog record;
- :func:`read_recording` -> :class:`Recording`: an MCAP recording, complete or truncated.
"""

from __future__ import annotations

import bisect
import json
import math
import struct
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any, NamedTuple

from gcs.json_values import finite_json
from gcs.mcap_index import compact_chunk_index
from uavm_sitl.contracts.errors import UavmError
from uavm_sitl.contracts.files import FileLimitError, load_json
from uavm_sitl.contracts.protocol.zenoh_schema import (
    CommandWrenchSample,
    Kind,
    KinematicState,
    PassivitySample,
    Sample,
    StateSample,
    WrenchSample,
    key_of,
)

FORMAT = "uavm-recording/1"
MAVLINK_TOPIC_PREFIX = "/mavlink/"
#: A new vehicle run starts this long (log time, ns) after the latest log time of the previous one.
RUN_GAP_NS = 1_000_000_000
#: Gaps in a key's sequence numbers this soon after joining are zenoh settling the subscription (see SeqTracker).
JOIN_SETTLE_SAMPLES = 100
#: MCAP chunk size (bytes, uncompressed); chunks are also closed by every :meth:`RecordingWriter.flush`.
#: The summary needs one chunk index record per chunk, kept until the file closes; held
#: serialized (:mod:`gcs.mcap_index`) that is ~270 bytes a chunk, ~1 MiB for an hour at
#: --speed max (~3,500 chunks; ~6 MiB as mcap's objects). Larger chunks would hold more in
#: the chunk buffer at any moment (8 MiB chunks: an 8 MiB swing of the recorder's memory).
CHUNK_SIZE = 1 << 20
TLOG_TIMESTAMP = struct.Struct(">Q")  # us since the Unix epoch, big-endian (pymavlink's tlog)
LIBRARY = "uavm-gcs record"

META_RECORDING, META_RUN, META_SUMMARY = "uavm.recording", "uavm.run", "uavm.summary"

_KIND_OF_SAMPLE: dict[type, Kind] = {
    WrenchSample: Kind.WRENCH,
    CommandWrenchSample: Kind.COMMAND_WRENCH,
    PassivitySample: Kind.PASSIVITY,
    StateSample: Kind.STATE,
}


# --- tlog -----------------------------------------------------------------------------------
def tlog_record(wall_us: int, frame: bytes | bytearray) -> bytes:
    """One tlog record: the 8-byte big-endian timestamp (us, Unix epoch) and the raw MAVLink frame."""
    return TLOG_TIMESTAMP.pack(wall_us) + bytes(frame)


# --- JSON -----------------------------------------------------------------------------------
def _dumps(doc: Any) -> bytes:
    """Compact, strict JSON (NaN and Inf become null: Foxglove's JSON.parse refuses them)."""
    try:
        return json.dumps(doc, separators=(",", ":"), allow_nan=False).encode()
    except ValueError:
        return json.dumps(finite_json(doc), separators=(",", ":"), allow_nan=False).encode()




def _jsonable(value: Any) -> Any:
    if isinstance(value, bytes | bytearray):
        return bytes(value).decode("latin-1")  # a char field pymavlink could not decode
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    return value


def mavlink_document(msg: Any) -> dict[str, Any]:
    """A received pymavlink message as a JSON-able dict: ``mavlink_header`` and its fields by name."""
    doc: dict[str, Any] = {
        "mavlink_header": {
            "system_id": msg.get_srcSystem(),
            "component_id": msg.get_srcComponent(),
            "sequence": msg.get_seq(),
            "message_id": msg.get_msgId(),
        }
    }
    names = getattr(msg, "fieldnames", None)
    if names is None or msg.get_type().startswith("UNKNOWN_"):
        doc["payload_hex"] = bytes(msg.get_msgbuf()).hex()
        return doc
    for name in names:
        doc[name] = _jsonable(getattr(msg, name))
    return doc


def mavlink_json(msg: Any) -> bytes:
    """:func:`mavlink_document` as strict JSON bytes."""
    return _dumps(mavlink_document(msg))


_HEADER_SCHEMA = {
    "type": "object",
    "description": "MAVLink frame header",
    "properties": {
        "system_id": {"type": "integer"},
        "component_id": {"type": "integer"},
        "sequence": {"type": "integer"},
        "message_id": {"type": "integer"},
    },
}
_NUMBER = {"type": ["number", "null"]}  # null: NaN or Inf on the wire
_INTEGER = {"type": "integer"}


def mavlink_schema(msg: Any) -> dict[str, Any]:
    """The JSON Schema of :func:`mavlink_document` for ``msg``'s message type (from pymavlink's class)."""
    name = msg.get_type()
    props: dict[str, Any] = {"mavlink_header": _HEADER_SCHEMA}
    names = getattr(msg, "fieldnames", None)
    if names is None or name.startswith("UNKNOWN_"):
        props["payload_hex"] = {"type": "string", "description": "the raw frame, hex: not in the recorder's dialect"}
        return {"title": f"mavlink.{name}", "type": "object", "properties": props}
    lengths = dict(zip(msg.ordered_fieldnames, msg.array_lengths, strict=True))
    units = getattr(msg, "fieldunits_by_name", {}) or {}
    enums = getattr(msg, "fieldenums_by_name", {}) or {}
    for field_name, ctype in zip(names, msg.fieldtypes, strict=True):
        length = lengths.get(field_name, 0)
        if ctype == "char":
            spec: dict[str, Any] = {"type": "string"}
        else:
            item = _NUMBER if ctype in ("float", "double") else _INTEGER
            spec = {"type": "array", "items": item, "maxItems": length} if length else dict(item)
        notes = [ctype + (f"[{length}]" if length else "")]
        if field_name in units:
            notes.append(f"unit {units[field_name]}")
        if field_name in enums:
            notes.append(f"enum {enums[field_name]}")
        spec["description"] = ", ".join(notes)
        props[field_name] = spec
    return {"title": f"mavlink.{name}", "type": "object", "properties": props}


_WRENCH_TEMPLATE = '{"seq":%d,"step":%d,"t":%r,"force":{"x":%r,"y":%r,"z":%r},"torque":{"x":%r,"y":%r,"z":%r}}'
_PASSIVITY_TEMPLATE = (
    '{"seq":%d,"step":%d,"t":%r,"E_obs_z":%r,"E_obs_w":%r,"D_z_pc":%r,"D_w_pc":%r,"port_energy_th":%r,'
    '"port_energy_uav":%r,"port_energy_m":%r,"port_energy_m_spring_damper":%r,"pc_z_active":%s,"pc_w_active":%s}'
)


_STATE_HALF_TEMPLATE = (
    '{"r_f":{"x":%r,"y":%r,"z":%r},"quaternion":{"x":%r,"y":%r,"z":%r,"w":%r},"v_g":{"x":%r,"y":%r,"z":%r},'
    '"w_f":{"x":%r,"y":%r,"z":%r},"q_m":[%r,%r,%r,%r,%r,%r]}'
)


def _state_half_document(state: KinematicState) -> dict[str, Any]:
    (x, y, z), (qx, qy, qz, qw), (vx, vy, vz), (wx, wy, wz) = state.r_f, state.quaternion, state.v_g, state.w_f
    return {
        "r_f": {"x": x, "y": y, "z": z}, "quaternion": {"x": qx, "y": qy, "z": qz, "w": qw},
        "v_g": {"x": vx, "y": vy, "z": vz}, "w_f": {"x": wx, "y": wy, "z": wz}, "q_m": list(state.q_m),
    }  # fmt: skip


def _state_json(sample: StateSample) -> bytes:
    """The state sample's JSON; with ideal sensing both halves are one object (see decode) and formatted once."""
    truth, estimate = sample.truth, sample.estimate
    values = truth.fields()
    if not math.isfinite(sum(values)):  # NaN, Inf (or an overflow: the slow path then)
        return _dumps(zenoh_document(sample))
    half = _STATE_HALF_TEMPLATE % values
    if estimate is not truth:
        values = estimate.fields()
        if not math.isfinite(sum(values)):
            return _dumps(zenoh_document(sample))
        other = _STATE_HALF_TEMPLATE % values
    else:
        other = half
    return f'{{"seq":{sample.seq:d},"step":{sample.step:d},"t":{sample.t!r},"truth":{half},"estimate":{other}}}'.encode()


def zenoh_document(sample: Sample) -> dict[str, Any]:
    """A Zenoh sample as a JSON-able dict (the layout of :func:`zenoh_json`)."""
    if isinstance(sample, StateSample):
        return {
            "seq": sample.seq, "step": sample.step, "t": sample.t,
            "truth": _state_half_document(sample.truth), "estimate": _state_half_document(sample.estimate),
        }  # fmt: skip
    if isinstance(sample, PassivitySample):
        return {
            "seq": sample.seq, "step": sample.step, "t": sample.t,
            "E_obs_z": sample.E_obs_z, "E_obs_w": sample.E_obs_w, "D_z_pc": sample.D_z_pc, "D_w_pc": sample.D_w_pc,
            "port_energy_th": sample.port_energy_th, "port_energy_uav": sample.port_energy_uav,
            "port_energy_m": sample.port_energy_m, "port_energy_m_spring_damper": sample.port_energy_m_spring_damper,
            "pc_z_active": bool(sample.pc_z_active), "pc_w_active": bool(sample.pc_w_active),
        }  # fmt: skip
    fx, fy, fz = sample.force
    tx, ty, tz = sample.torque
    return {
        "seq": sample.seq, "step": sample.step, "t": sample.t,
        "force": {"x": fx, "y": fy, "z": fz}, "torque": {"x": tx, "y": ty, "z": tz},
    }  # fmt: skip


def zenoh_json(sample: Sample) -> bytes:
    """A Zenoh sample as strict JSON bytes (a string template: ~4x faster than json.dumps, 1 kHz x 4 keys)."""
    if isinstance(sample, StateSample):
        return _state_json(sample)
    if isinstance(sample, PassivitySample):
        values = (
            sample.t, sample.E_obs_z, sample.E_obs_w, sample.D_z_pc, sample.D_w_pc, sample.port_energy_th,
            sample.port_energy_uav, sample.port_energy_m, sample.port_energy_m_spring_damper,
        )  # fmt: skip
        if not math.isfinite(sum(values)):  # NaN, Inf (or an overflow: the slow path then)
            return _dumps(zenoh_document(sample))
        flags = ("true" if sample.pc_z_active else "false", "true" if sample.pc_w_active else "false")
        return (_PASSIVITY_TEMPLATE % (sample.seq, sample.step, *values, *flags)).encode()
    values = (sample.t, *sample.force, *sample.torque)
    if not math.isfinite(sum(values)):  # NaN, Inf (or an overflow: the slow path then)
        return _dumps(zenoh_document(sample))
    return (_WRENCH_TEMPLATE % (sample.seq, sample.step, *values)).encode()


def _vec(unit: str, frame: str) -> dict[str, Any]:
    return {
        "type": "object",
        "description": f"{unit}, {frame}",
        "properties": {a: {"type": ["number", "null"]} for a in "xyz"},
    }


def _common_props() -> dict[str, Any]:
    return {
        "seq": {"type": "integer", "description": "sequence number, contiguous per key from 0 in each vehicle run"},
        "step": {"type": "integer", "description": "control-step index k"},
        "t": {"type": "number", "description": "s, simulation time k * SIM_DT"},
    }


def _state_half_schema(description: str) -> dict[str, Any]:
    number = {"type": ["number", "null"]}
    return {
        "type": "object",
        "description": description,
        "properties": {
            "r_f": _vec("m, position of the origin of {f}", "{g} ENU"),
            "quaternion": {
                "type": "object",
                "description": "unit quaternion of gR_f ({g} <- {f} FLU), w >= 0",
                "properties": {a: number for a in "xyzw"},
            },
            "v_g": _vec("m/s, velocity of the origin of {f}", "{g} ENU"),
            "w_f": _vec("rad/s, angular velocity of {f}", "{f} FLU"),
            "q_m": {
                "type": "array",
                "items": number,
                "minItems": 6,
                "maxItems": 6,
                "description": "rad, the arm's joint angles, joint 1 first",
            },
        },
    }


def zenoh_schema(kind: Kind) -> dict[str, Any]:
    """The JSON Schema of the messages of ``kind`` (units and frames in the descriptions)."""
    props = _common_props()
    kind = Kind(kind)
    if kind is Kind.STATE:
        title, desc = "uavm.state", "the vehicle's pose, velocities and joint angles: the truth and the controllers' estimate"
        props |= {
            "truth": _state_half_schema("the plant's true state at the start of the step"),
            "estimate": _state_half_schema("what the controllers used (equal to the truth with SIM_SENSED = 0)"),
        }
    elif kind is Kind.WRENCH:
        title, desc = "uavm.arm.wrench", "the environment's wrench on the end-effector at the origin of {e}"
        props |= {"force": _vec("N", "{g} ENU"), "torque": _vec("N m", "{g} ENU")}
    elif kind is Kind.COMMAND_WRENCH:
        title, desc = "uavm.arm.command_wrench", "eta_m of eq. (26) without g_m, dual to the end-effector twist"
        props |= {"force": _vec("N", "{f} FLU"), "torque": _vec("N m", "{f} FLU")}
    else:
        title, desc = "uavm.passivity", "passivity observers/controllers, eqs. (24)-(25), and port energies, eq. (8)"
        number = {"type": ["number", "null"]}
        props |= {
            "E_obs_z": number | {"description": "J, observed energy of the body-z port (eq. 24)"},
            "E_obs_w": number | {"description": "J, observed energy of the rotational port (eq. 25)"},
            "D_z_pc": number | {"description": "N s/m, PC damping on the body-z port"},
            "D_w_pc": number | {"description": "N m s/rad, PC damping on the rotational port"},
            "port_energy_th": number | {"description": "J, work of eta_th (eq. 8)"},
            "port_energy_uav": number | {"description": "J, work of eta_uav"},
            "port_energy_m": number | {"description": "J, work of eta_m with g_m"},
            "port_energy_m_spring_damper": number | {"description": "J, work of the spring-damper part of eta_m"},
            "pc_z_active": {"type": "boolean", "description": "the body-z PC dissipates"},
            "pc_w_active": {"type": "boolean", "description": "the rotational PC dissipates"},
        }
    return {"title": title, "description": desc, "type": "object", "properties": props}


def zenoh_topic(sample: Sample, sysid: int) -> str:
    """The topic (= the Zenoh key expression) of ``sample`` from vehicle ``sysid``."""
    return key_of(_KIND_OF_SAMPLE[type(sample)], sysid)


# --- time across vehicle runs (pure) -------------------------------------------------------
class Timeline:
    """MCAP log time (ns) from simulation time: run r is offset so that log time never goes back.

    Run 0 has offset 0 (log time = simulation time). The first time any stream
    reports run r+1, its offset becomes the latest log time so far plus
    :data:`RUN_GAP_NS`; ``on_new_run(run, offset_ns)`` is called then.
    """

    def __init__(self) -> None:
        self.offsets_ns: list[int] = [0]
        self.high_water_ns = 0
        self.new_runs: list[tuple[int, int]] = []  # (run, offset_ns) created since the last take

    def offset_ns(self, run: int) -> int:
        while len(self.offsets_ns) <= run:
            offset = self.high_water_ns + RUN_GAP_NS
            self.offsets_ns.append(offset)
            self.new_runs.append((len(self.offsets_ns) - 1, offset))
        return self.offsets_ns[run]

    def log_time_ns(self, run: int, sim_ns: int) -> int:
        t = self.offset_ns(run) + max(0, sim_ns)
        self.high_water_ns = max(self.high_water_ns, t)
        return t

    @property
    def runs(self) -> int:
        return len(self.offsets_ns)


@dataclass
class MavlinkClock:
    """The vehicle's simulation clock as its MAVLink ``time_boot_ms`` fields tell it.

    A time earlier than the latest one means the vehicle restarted: a new run.
    ``recorded_ms`` adds up the simulation time covered in every run.
    """

    run: int = 0
    latest_ms: int | None = None
    first_ms: int | None = None  # of the current run
    previous_runs_ms: int = 0  # simulation time covered by the runs before the current one

    def update(self, time_boot_ms: int) -> bool:
        """Account for one ``time_boot_ms``; True if it starts a new run."""
        restarted = self.latest_ms is not None and time_boot_ms < self.latest_ms
        if restarted:
            self.previous_runs_ms += self.run_ms
            self.run += 1
            self.first_ms = None
        if self.first_ms is None:
            self.first_ms = time_boot_ms
        self.latest_ms = time_boot_ms
        return restarted

    @property
    def run_ms(self) -> int:
        """Simulation time covered by the current run (ms)."""
        if self.first_ms is None or self.latest_ms is None:
            return 0
        return self.latest_ms - self.first_ms

    @property
    def recorded_ms(self) -> int:
        return self.previous_runs_ms + self.run_ms

    @property
    def sim_ns(self) -> int:
        """Latest simulation time (ns) of the current run (0 before any)."""
        return 0 if self.latest_ms is None else self.latest_ms * 1_000_000


@dataclass
class SeqTracker:
    """Sequence numbers of one Zenoh key: dropped samples, where each run was joined, which run a sample is in.

    ``generation`` counts the recorder's subscriptions: a sample of a newer
    subscription taken after the MAVLink clock saw a restart starts that run;
    a sequence number that goes back starts a new run by itself (Zenoh saw
    the restart first). A forward jump is a gap: samples dropped. Except
    right after a join: zenoh 1.x may hand a new subscriber one payload before
    its declaration has settled and then skip a payload or two (seen in about
    one join in five, on loopback); gaps within the first
    :data:`JOIN_SETTLE_SAMPLES` samples after a join are counted as
    ``join_skipped``, not as dropped.
    """

    run: int = 0
    generation: int = 0
    expected: int | None = None
    received: int = 0
    dropped: int = 0
    join_skipped: int = 0
    joined: list[tuple[int, int]] = field(default_factory=list)  # (run, first seq received)
    latest_t: float | None = None
    since_join: int = 0  # samples received since the latest join

    def observe(self, seq: int, generation: int, mavlink_run: int) -> int:
        """Account for one sample; returns its run."""
        if self.expected is None or (generation > self.generation and mavlink_run > self.run):
            self.run = mavlink_run
            self._join(seq)
        elif seq < self.expected:
            self.run = max(self.run + 1, mavlink_run)
            self._join(seq)
        elif seq > self.expected:
            if self.since_join < JOIN_SETTLE_SAMPLES:
                self.join_skipped += seq - self.expected
            else:
                self.dropped += seq - self.expected
        self.generation = max(self.generation, generation)
        self.expected = seq + 1
        self.received += 1
        self.since_join += 1
        return self.run

    def _join(self, seq: int) -> None:
        self.joined.append((self.run, seq))
        self.since_join = 0


# --- writing --------------------------------------------------------------------------------
class RecordingWriter:
    """The MCAP file and the tlog of one recording; :meth:`close` finishes both (idempotent)."""

    def __init__(self, mcap_path: Path, tlog_path: Path, metadata: dict[str, str]) -> None:
        from mcap.writer import CompressionType, Writer

        self.mcap_path, self.tlog_path = mcap_path, tlog_path
        self._mcap_file: IO[bytes] = open(mcap_path, "wb")  # noqa: SIM115 - closed in close()
        try:
            self._tlog: IO[bytes] = open(tlog_path, "wb")  # noqa: SIM115
        except OSError:
            self._mcap_file.close()
            raise
        self._writer = Writer(self._mcap_file, chunk_size=CHUNK_SIZE, compression=CompressionType.ZSTD)
        compact_chunk_index(self._writer)  # the summary's chunk index as bytes: ~270 B a chunk, not ~1.6 kB
        self._writer.start(profile="", library=LIBRARY)
        self._writer.add_metadata(META_RECORDING, {"format": FORMAT, **metadata})
        self._channels: dict[str, int] = {}
        self.counts: dict[str, int] = {}
        self.closed = False
        self._scene3d: Any = None  # gcs.view.foxglove.Scene3dTopics, made with the first state sample

    def _channel(self, topic: str, schema: dict[str, Any], source: str) -> int:
        channel = self._channels.get(topic)
        if channel is None:
            schema_id = self._writer.register_schema(str(schema["title"]), "jsonschema", _dumps(schema))
            channel = self._writer.register_channel(topic, "json", schema_id, {"source": source})
            self._channels[topic] = channel
            self.counts[topic] = 0
        return channel

    def mavlink(self, msg: Any, log_time_ns: int, wall_ns: int) -> None:
        """One MAVLink message: its raw frame into the tlog, its JSON on ``/mavlink/<MSGNAME>``."""
        self._tlog.write(tlog_record(wall_ns // 1000, msg.get_msgbuf()))
        topic = MAVLINK_TOPIC_PREFIX + msg.get_type()
        channel = self._channels.get(topic)
        if channel is None:
            channel = self._channel(topic, mavlink_schema(msg), "mavlink")
        self._writer.add_message(channel, log_time_ns, mavlink_json(msg), wall_ns, msg.get_seq())
        self.counts[topic] += 1

    def zenoh(self, sample: Sample, sysid: int, log_time_ns: int, wall_ns: int) -> None:
        """One Zenoh sample as JSON on the topic named after its key."""
        topic = zenoh_topic(sample, sysid)
        channel = self._channels.get(topic)
        if channel is None:
            channel = self._channel(topic, zenoh_schema(_KIND_OF_SAMPLE[type(sample)]), "zenoh")
        self._writer.add_message(channel, log_time_ns, zenoh_json(sample), wall_ns, sample.seq & 0xFFFFFFFF)
        self.counts[topic] += 1
        if isinstance(sample, StateSample):
            self._scene(sample, log_time_ns, wall_ns)

    def _scene(self, sample: StateSample, log_time_ns: int, wall_ns: int) -> None:
        """The robot in 3D for Foxglove (``/tf``, ``/scene``: :mod:`gcs.view.foxglove`) from a state sample."""
        if self._scene3d is None:
            from gcs.view.foxglove import Scene3dTopics

            self._scene3d = Scene3dTopics()
        for topic, schema, payload in self._scene3d.on_state(sample, log_time_ns):
            channel = self._channels.get(topic)
            if channel is None:
                channel = self._channel(topic, schema, "uavm-gcs")
            self._writer.add_message(channel, log_time_ns, payload, wall_ns, self.counts[topic] & 0xFFFFFFFF)
            self.counts[topic] += 1

    def metadata(self, name: str, data: dict[str, Any]) -> None:
        """A metadata record (values stored as strings; non-strings as JSON)."""
        self._writer.add_metadata(name, {k: v if isinstance(v, str) else json.dumps(v) for k, v in data.items()})

    def flush(self) -> None:
        """Close the MCAP chunk in progress and push both files to the OS (a kill -9 keeps all of it)."""
        flush = getattr(self._writer, "flush", None)
        if flush is not None:
            flush()
        else:  # older mcap releases have no public flush: finish the chunk privately
            self._writer._Writer__finalize_chunk()  # type: ignore[attr-defined]
            self._mcap_file.flush()
        self._tlog.flush()

    def close(self, summary: dict[str, Any] | None = None) -> None:
        """Write ``summary`` (metadata ``uavm.summary``), the MCAP summary and footer; close both files."""
        if self.closed:
            return
        self.closed = True
        try:
            if summary is not None:
                self.metadata(META_SUMMARY, summary)
            self._writer.finish()
        finally:
            self._mcap_file.close()
            self._tlog.close()


# --- reading --------------------------------------------------------------------------------
class RecordedMessage(NamedTuple):
    """One message of a recording: its times (ns), its run and its decoded JSON."""

    log_time_ns: int
    publish_time_ns: int
    run: int
    sim_time_s: float  # log time less the run's offset: the vehicle's simulation time
    data: dict[str, Any]


@dataclass(frozen=True)
class RunInfo:
    """One vehicle run (between restarts) as the ``uavm.run`` metadata gives it."""

    run: int
    offset_ns: int
    sysid: int | None
    zenoh: str | None


@dataclass
class Recording:
    """What :func:`read_recording` found: messages per topic, metadata, runs, and whether the file was complete.

    Messages stay as their JSON bytes until asked for (:meth:`iter_topic`,
    :meth:`topic`): a minute of flight is ~200,000 of them.
    """

    path: Path
    raw: dict[str, list[tuple[int, int, bytes]]]  # topic -> (log_time_ns, publish_time_ns, JSON), by log time
    metadata: dict[str, list[dict[str, str]]]
    runs: list[RunInfo]
    truncated: bool  # no footer: the recorder was killed (or the file was cut)
    problem: str | None = None  # what stopped the reading early, if anything

    def topics(self) -> list[str]:
        return sorted(self.raw)

    def run_of(self, log_time_ns: int) -> RunInfo:
        """The vehicle run a log time belongs to."""
        index = bisect.bisect_right([r.offset_ns for r in self.runs], log_time_ns) - 1
        return self.runs[max(0, index)]

    def count(self, name: str, run: int | None = None) -> int:
        """How many messages topic ``name`` has (in run ``run``, if given)."""
        entries = self.raw.get(name, [])
        return len(entries) if run is None else sum(1 for e in entries if self.run_of(e[0]).run == run)

    def iter_topic(self, name: str, run: int | None = None) -> Iterator[RecordedMessage]:
        """The messages of topic ``name`` (of run ``run`` only, if given), decoded one by one, in log-time order."""
        for log_time, publish_time, data in self.raw.get(name, []):
            info = self.run_of(log_time)
            if run is None or info.run == run:
                yield RecordedMessage(log_time, publish_time, info.run, (log_time - info.offset_ns) * 1e-9, _payload(data))

    def topic(self, name: str, run: int | None = None) -> list[RecordedMessage]:
        """:meth:`iter_topic` as a list."""
        return list(self.iter_topic(name, run))

    def summary(self) -> dict[str, Any] | None:
        """The ``uavm.summary`` metadata (JSON values decoded), None if the recorder did not finish."""
        entries = self.metadata.get(META_SUMMARY)
        return {k: _loads_or_text(v) for k, v in entries[-1].items()} if entries else None


def _payload(data: bytes) -> Any:
    """A message's JSON; a payload nested too deeply is a ValueError like any other that is not what record writes."""
    try:
        return load_json(data)
    except FileLimitError as exc:
        raise ValueError(f"JSON {exc.reason}") from None


def _loads_or_text(value: str) -> Any:
    try:
        return load_json(value)
    except ValueError:  # also nested deeper than MAX_NESTING
        return value


def _runs(metadata: dict[str, list[dict[str, str]]]) -> list[RunInfo]:
    runs: dict[int, RunInfo] = {0: RunInfo(0, 0, None, None)}
    for entry in metadata.get(META_RUN, []):
        try:
            run = int(entry["run"])
            sysid = int(entry["sysid"]) if entry.get("sysid", "null") != "null" else None
            runs[run] = RunInfo(run, int(entry["offset_ns"]), sysid, _loads_or_text(entry.get("zenoh", "null")))
        except (KeyError, ValueError):
            continue
    return [runs[r] for r in sorted(runs)]


def _iter_records(stream: IO[bytes]) -> Iterator[Any]:
    from mcap.stream_reader import StreamReader

    yield from StreamReader(stream).records


def read_recording(path: Path | str) -> Recording:
    """Every message of an MCAP recording, also of one whose writer was killed (``truncated``).

    Reads the file sequentially (no index needed) and stops at the first
    incomplete record: a recording cut by ``kill -9`` yields everything up to
    its last complete chunk. UavmError if the file is not an MCAP file at all.
    """
    from mcap.exceptions import InvalidMagic, McapError
    from mcap.records import Channel, Footer, Message, Metadata, Schema

    path = Path(path)
    channels: dict[int, str] = {}
    raw: dict[str, list[tuple[int, int, bytes]]] = {}
    metadata: dict[str, list[dict[str, str]]] = {}
    footer, problem = False, None
    try:
        with open(path, "rb") as stream:
            for record in _iter_records(stream):
                if isinstance(record, Message):
                    topic = channels.get(record.channel_id)
                    if topic is not None:
                        raw.setdefault(topic, []).append((record.log_time, record.publish_time, record.data))
                elif isinstance(record, Channel):
                    channels[record.id] = record.topic
                    raw.setdefault(record.topic, [])
                elif isinstance(record, Metadata):
                    metadata.setdefault(record.name, []).append(dict(record.metadata))
                elif isinstance(record, Footer):
                    footer = True
                elif isinstance(record, Schema):
                    pass
    except InvalidMagic:
        if not channels and not metadata:
            raise UavmError(f"{path} is not an MCAP file") from None
        problem = "bad magic at the end"
    except OSError as exc:
        raise UavmError(f"cannot read {path}: {exc}") from None
    except (McapError, struct.error, EOFError, ValueError) as exc:  # a record cut short
        problem = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
    except Exception as exc:
        problem = f"{type(exc).__name__}: {exc}"
    for entries in raw.values():
        entries.sort(key=lambda e: e[0])
    return Recording(path, raw, metadata, _runs(metadata), truncated=not footer, problem=problem)
