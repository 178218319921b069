"""How ``uavm-gcs`` commands show what they found: the status screen, parameter tables. Pure (no I/O).

- :class:`VehicleStatus` -- one snapshot of a vehicle (every part optional: what did not
  arrive in time is shown as "n/a"); :meth:`~VehicleStatus.as_json` (``status --json``),
  :func:`status_lines` (plain text: not a terminal), :func:`status_rich` (a rich renderable).
- :func:`param_lines`, :func:`param_table` -- ``params list`` / ``get`` as text or a rich table.
- :func:`vector` -- a vector as text, never "-0.00".

Frames as they are labelled on screen: positions relative to home in NED (MAVLink) and ENU
(the simulator's {g}); attitude as MAVLink sends it (roll, pitch, yaw of FRD in NED, deg)
and as the simulator reads it (FLU in ENU: pitch and yaw converted); the end-effector pose
x_e in the fuselage frame {f} (FLU, m and deg); the contact force in NED (N).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

from gcs.commands_logic import ParamRow, show_value
from uavm_sitl.contracts.protocol.enums import MissionState
from uavm_sitl.contracts.rotations import wrap_180

MISSION_STATES = {int(s): s.name.lower().replace("_", " ") for s in MissionState}  # 3: "active"
Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class EeState:
    """UAVM_EE_STATE: x_e in {f} (FLU; m, rad), the contact flag and force (NED, N)."""

    pose: tuple[float, float, float, float, float, float]
    contact: bool
    force_ned: Vec3

    @property
    def force_n(self) -> float:
        return math.hypot(*self.force_ned)


@dataclass(frozen=True)
class Passivity:
    """One ``uavm/<sysid>/passivity`` sample (PassivitySample's fields): J, N*s/m, N*m*s/rad, flags."""

    t: float
    E_obs_z: float
    E_obs_w: float
    D_z_pc: float
    D_w_pc: float
    port_energy_th: float
    port_energy_uav: float
    port_energy_m: float
    port_energy_m_spring_damper: float
    pc_z_active: bool
    pc_w_active: bool


@dataclass
class VehicleStatus:
    """A snapshot of one vehicle; None where nothing arrived in time."""

    system_id: int
    connect: str
    sim_s: float | None = None
    mode: str | None = None  # PX4's name
    armed: bool | None = None
    landed: str | None = None  # MAVSDK LandedState name
    position_ned: Vec3 | None = None  # m rel. home
    velocity_ned: Vec3 | None = None  # m/s
    attitude_frd_deg: Vec3 | None = None  # roll, pitch, yaw (NED heading) deg
    home: Vec3 | None = None  # lat deg, lon deg, alt m AMSL
    ee: EeState | None = None
    zenoh_endpoint: str = ""
    passivity: Passivity | None = None
    zenoh_error: str | None = None
    battery_v: float | None = None
    battery_pct: float | None = None
    health_ok: bool | None = None
    health_failing: list[str] = field(default_factory=list)
    mission: tuple[int, int, int] | None = None  # seq, total, MISSION_STATE

    @property
    def position_enu(self) -> Vec3 | None:
        p = self.position_ned
        return None if p is None else (p[1], p[0], -p[2])

    @property
    def attitude_flu_deg(self) -> Vec3 | None:
        """(roll, pitch, yaw) of FLU in ENU: roll the same, pitch negated, yaw = 90 - NED yaw."""
        a = self.attitude_frd_deg
        return None if a is None else (a[0], -a[1], wrap_180(90.0 - a[2]))

    def as_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "system_id": self.system_id, "connect": self.connect, "t": self.sim_s, "mode": self.mode,
            "armed": self.armed, "landed_state": self.landed, "home": _vec(self.home, ("lat_deg", "lon_deg", "alt_amsl_m")),
            "position_ned_m": _vec(self.position_ned, ("north", "east", "down")),
            "position_enu_m": _vec(self.position_enu, ("east", "north", "up")),
            "velocity_ned_m_s": _vec(self.velocity_ned, ("north", "east", "down")),
            "attitude_frd_ned_deg": _vec(self.attitude_frd_deg, ("roll", "pitch", "yaw")),
            "attitude_flu_enu_deg": _vec(self.attitude_flu_deg, ("roll", "pitch", "yaw")),
            "battery": None if self.battery_v is None else {"voltage_v": self.battery_v, "remaining_pct": self.battery_pct},
            "health": {"all_ok": self.health_ok, "failing": list(self.health_failing)},
            "mission": None if self.mission is None else
            {"current": self.mission[0], "total": self.mission[1], "state": MISSION_STATES.get(self.mission[2], "?")},
        }  # fmt: skip
        if self.ee is not None:
            x, y, z, roll, pitch, yaw = self.ee.pose
            out["end_effector"] = {
                "x_e_f_m": {"x": x, "y": y, "z": z},
                "x_e_f_deg": {"roll": math.degrees(roll), "pitch": math.degrees(pitch), "yaw": math.degrees(yaw)},
                "contact": self.ee.contact, "force_ned_n": _vec(self.ee.force_ned, ("north", "east", "down")),
                "force_n": self.ee.force_n,
            }  # fmt: skip
        else:
            out["end_effector"] = None
        out["zenoh"] = {"endpoint": self.zenoh_endpoint, "error": self.zenoh_error,
                        "passivity": None if self.passivity is None else asdict(self.passivity)}  # fmt: skip
        return out


def _vec(v: Sequence[float] | None, names: Sequence[str]) -> dict[str, float] | None:
    return None if v is None else dict(zip(names, (float(x) for x in v), strict=True))


NA = "n/a"


def _num(x: float, fmt: str) -> str:
    """``x`` formatted, never as "-0.00" (a tiny negative rounds to zero)."""
    text = format(x, fmt)
    return format(0.0, fmt) if float(text) == 0.0 else text


def _f(v: float | None, fmt: str = ".2f") -> str:
    return NA if v is None else _num(v, fmt)


def vector(v: Sequence[float] | None, fmt: str = "6.2f") -> str:
    """``(x, y, z)`` formatted (n/a for None), never "-0.00"."""
    return NA if v is None else "(" + ", ".join(_num(x, fmt) for x in v) + ")"


_v = vector


def _yes(v: bool | None, yes: str = "yes", no: str = "no") -> str:
    return NA if v is None else (yes if v else no)


def status_sections(s: VehicleStatus) -> list[tuple[str, list[tuple[str, str]]]]:
    """The status screen as (section, [(label, value)]) in display order."""
    t = NA if s.sim_s is None else f"{s.sim_s:.3f} s"
    landed = NA if s.landed is None else s.landed.lower().replace("_", " ")
    vehicle = [("mode", s.mode or NA), ("armed", _yes(s.armed)), ("landed state", landed), ("sim time", t)]
    if s.mission is not None:
        seq, total, state = s.mission
        vehicle.append(("mission", f"item {seq} of {total} ({MISSION_STATES.get(state, '?')})" if total < 65535 else "none"))
    pos = [
        ("ENU (e, n, u) m", _v(s.position_enu)),
        ("NED (n, e, d) m", _v(s.position_ned)),
        ("velocity NED m/s", _v(s.velocity_ned)),
        ("attitude FRD/NED deg", _v(s.attitude_frd_deg, "7.2f") + ("" if s.attitude_frd_deg is None else " roll, pitch, yaw")),
        ("attitude FLU/ENU deg", _v(s.attitude_flu_deg, "7.2f")),
        ("home", NA if s.home is None else f"{s.home[0]:.7f}, {s.home[1]:.7f}, {s.home[2]:.2f} m AMSL"),
    ]
    if s.ee is None:
        ee = [("x_e in {f}", NA)]
    else:
        x, y, z, roll, pitch, yaw = s.ee.pose
        ee = [
            ("position {f} FLU m", _v((x, y, z), "6.3f")),
            ("orientation {f} deg", _v(tuple(math.degrees(a) for a in (roll, pitch, yaw)), "7.2f") + " roll, pitch, yaw"),
            ("contact", f"{_yes(s.ee.contact)}, |F| {_num(s.ee.force_n, '.2f')} N, NED {_v(s.ee.force_ned, '.2f')} N"),
        ]
    if s.passivity is not None:
        p = s.passivity
        po = [
            ("E_obs z / w (J)", f"{_num(p.E_obs_z, '.3f')} / {_num(p.E_obs_w, '.3f')}"),
            ("PC z", f"{'ACTIVE' if p.pc_z_active else 'idle'}, D_z^pc {_num(p.D_z_pc, '.2f')} N*s/m"),
            ("PC w", f"{'ACTIVE' if p.pc_w_active else 'idle'}, D_w^pc {_num(p.D_w_pc, '.3f')} N*m*s/rad"),
            ("port energy (J)", (f"th {_num(p.port_energy_th, '.2f')}, uav {_num(p.port_energy_uav, '.2f')},"
                                 f" m {_num(p.port_energy_m, '.2f')}, m spring-damper {_num(p.port_energy_m_spring_damper, '.2f')}")),
            ("sample t", f"{p.t:.3f} s from {s.zenoh_endpoint}"),
        ]  # fmt: skip
    else:
        po = [("Zenoh", f"unreachable: {s.zenoh_error}" if s.zenoh_error else f"no sample from {s.zenoh_endpoint}")]
    battery = NA if s.battery_v is None else f"{s.battery_v:.2f} V, {_f(s.battery_pct, '.0f')} %"
    health = _yes(s.health_ok, "all ok", "NOT ok: " + ", ".join(s.health_failing))
    return [
        (f"vehicle {s.system_id} at {s.connect}", vehicle),
        ("UAV (relative to home)", pos),
        ("end-effector", ee),
        ("passivity (Zenoh)", po),
        ("power and health", [("battery", battery), ("health", health)]),
    ]


def status_lines(s: VehicleStatus) -> list[str]:
    """The status screen as plain text lines."""
    lines: list[str] = []
    for title, rows in status_sections(s):
        lines.append(title)
        width = max(len(label) for label, _ in rows)
        lines.extend(f"  {label:<{width}}  {value}" for label, value in rows)
    return lines


def status_rich(s: VehicleStatus) -> Any:
    """The status screen as a rich renderable: one two-column table per section."""
    from rich.console import Group
    from rich.table import Table
    from rich.text import Text

    parts: list[Any] = []
    for title, rows in status_sections(s):
        table = Table.grid(padding=(0, 2))
        table.add_column(style="cyan", no_wrap=True)
        table.add_column()
        for label, value in rows:
            alert = "NOT ok" in value or value.startswith("unreachable") or "ACTIVE" in value
            table.add_row(f"  {label}", Text(value, style="red" if alert else ""))
        parts += [Text(title, style="bold"), table]
    return Group(*parts)


# --- parameters ----------------------------------------------------------------------------
def param_cells(row: ParamRow) -> tuple[str, str, str, str, str]:
    """(name, value, unit, bounds, doc) of one parameter."""
    value = show_value(row.spec, row.value)
    if row.spec is None:
        return (row.name, value, "", "", "(not in the registry)")
    s = row.spec
    changed = "*" if row.as_json().get("changed") else ""
    bounds = f"[{show_value(s, s.min)}, {show_value(s, s.max)}]"
    return (row.name, value + changed, s.unit, bounds, s.doc)


def param_lines(rows: Sequence[ParamRow]) -> list[str]:
    """``params list`` as aligned text (a * marks values that differ from the default)."""
    cells = [param_cells(r) for r in rows]
    if not cells:
        return []
    widths = [max(len(c[i]) for c in cells) for i in range(4)]
    return [f"{c[0]:<{widths[0]}}  {c[1]:>{widths[1]}}  {c[2]:<{widths[2]}}  {c[3]:<{widths[3]}}  {c[4]}".rstrip() for c in cells]


def param_table(rows: Sequence[ParamRow]) -> Any:
    from rich.table import Table

    table = Table(title=f"{len(rows)} parameters (* differs from the default)")
    for name, justify in (("name", "left"), ("value", "right"), ("unit", "left"), ("bounds", "left"), ("doc", "left")):
        table.add_column(name, justify=justify, overflow="fold")  # type: ignore[arg-type]
    for row in rows:
        table.add_row(*param_cells(row))
    return table
