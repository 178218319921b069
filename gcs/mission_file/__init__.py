"""Mission files: YAML missions for the UAV-M, validated, and converted to and from MISSION_ITEM_INT.

The format is described in ``gcs/missions/README.md`` and its JSON Schema (draft 2020-12)
ships as ``gcs/schemas/mission.schema.json``. I/O-free apart from :func:`load_mission`
reading one file (:mod:`~gcs.mission_file.loading`): no sockets, no clock, no MAVLink codec.

Interface
---------
- :func:`load_mission` ``(path) -> MissionPlan``; :func:`parse_mission` ``(text, filename)``
  does the same for text. Every fault raises :class:`MissionFileError` (file, line,
  reason; ``str()`` is ``"wall.yaml:12: items[3].ee.pitch_deg: 95 is beyond ±80 deg (RPY
  singular)"``): YAML syntax, tabs, duplicate keys, wrong types, unknown keys and item
  kinds (with a "did you mean"), out-of-range or non-finite numbers, rules between items.
- :class:`MissionPlan` -- frozen: ``items``, ``frame`` ("enu" | "ned"), ``name``,
  ``description``, ``params``, ``requires``; the items are :class:`Takeoff`,
  :class:`Waypoint`, :class:`EndEffector`, :class:`Hold`, :class:`Speed`, :class:`Land`,
  :class:`ReturnToLaunch`. UAV positions are stored as written, in metres relative to
  home in the plan's frame; :meth:`MissionPlan.enu` / :meth:`MissionPlan.ned` convert.
  Constructing one validates it (:class:`MissionValueError` names the item and field).
- :func:`to_mission_items` ``(plan, home=None, *, position_frame="local_ned") -> list[ItemFields]``:
  the exact MISSION_ITEM_INT field values (floats already float32, as on the wire).
- :func:`from_mission_items` ``(items, home=None, *, frame="enu") -> MissionPlan`` (download);
  values come back as the shortest decimals that encode to the same wire values, so
  ``from_mission_items(to_mission_items(plan)) == plan`` for values within the wire's
  precision (x/y 0.1 mm, other fields float32: about 7 significant digits).
- :func:`dump_mission` ``(plan) -> str``: YAML that :func:`parse_mission` reads back to ``plan``.
- :class:`ItemFields` (the MISSION_ITEM_INT fields both sides share, from
  :mod:`uavm_sitl.contracts.protocol.mission_items`: ``==`` compares values, its ``same_on_the_wire``
  the float32 wire encoding), :class:`MavCmd`, :class:`MavFrame`.

Frames (docs/architecture.md): the simulator is ENU/FLU inside, MAVLink NED/FRD. UAV positions go
out in MAV_FRAME_LOCAL_NED (origin home, x north / y east in m * 1e4, z down in m), as
the vehicle's ``firmware_sim/core/flight/mission.py`` documents: exact to 0.1 mm, no geodesy,
and the GCS needs not know the vehicle's ``--home``. ``position_frame="global_relative_alt_int"``
sends latitude/longitude (degE7, about 1 cm) through ``home`` instead, for autopilots that
refuse local frames in missions (PX4). End-effector poses travel in {f} (FLU) as the
dialect's MAV_CMD_UAVM_EE_SETPOINT defines: x/y m * 1e4, z m, roll/pitch/yaw in rad.

Modules, lowest first (each imports only those above it)
--------------------------------------------------------
- :mod:`~gcs.mission_file.errors` -- MissionFileError, MissionValueError, format_path;
- :mod:`~gcs.mission_file.prose` -- values as the error messages write them;
- :mod:`~gcs.mission_file.schema` -- the JSON Schema, its ``x-contract`` bounds filled from
  :mod:`uavm_sitl.contracts.limits`, the numeric ranges read from it;
- :mod:`~gcs.mission_file.items` -- the item dataclasses; :mod:`~gcs.mission_file.plan` -- MissionPlan
  and the rules between items;
- :mod:`~gcs.mission_file.wire`, :mod:`~gcs.mission_file.encoding`, :mod:`~gcs.mission_file.decoding`
  -- MISSION_ITEM_INT out and back;
- :mod:`~gcs.mission_file.composer` (YAML with line numbers), :mod:`~gcs.mission_file.schema_errors`
  (schema violations as one line), :mod:`~gcs.mission_file.loading` (file -> plan),
  :mod:`~gcs.mission_file.writing` (plan -> file).
"""

from __future__ import annotations

from gcs.mission_file.decoding import (
    from_mission_items,
)
from gcs.mission_file.encoding import (
    PositionFrame,
    to_mission_items,
)
from gcs.mission_file.errors import (
    DocPath,
    MissionFileError,
    MissionValueError,
    PathPart,
    format_path,
)
from gcs.mission_file.items import (
    ITEM_TYPES,
    KINDS,
    EndEffector,
    Hold,
    Item,
    Land,
    ReturnToLaunch,
    Speed,
    SpeedValue,
    Takeoff,
    Waypoint,
)
from gcs.mission_file.loading import (
    load_mission,
    parse_mission,
)
from gcs.mission_file.plan import (
    Frame,
    MissionPlan,
    ParamValues,
)
from gcs.mission_file.schema import (
    FORMAT_VERSION,
    SCHEMA,
)
from gcs.mission_file.wire import (
    HomeLike,
)
from gcs.mission_file.writing import _num as _num  # the tests write numbers as the files do
from gcs.mission_file.writing import dump_mission
from uavm_sitl.contracts.protocol.mission_items import ItemFields, MavCmd, MavFrame

__all__ = [
    "FORMAT_VERSION",
    "ITEM_TYPES",
    "KINDS",
    "SCHEMA",
    "DocPath",
    "EndEffector",
    "Frame",
    "Hold",
    "HomeLike",
    "Item",
    "ItemFields",
    "Land",
    "MavCmd",
    "MavFrame",
    "MissionFileError",
    "MissionPlan",
    "MissionValueError",
    "ParamValues",
    "PathPart",
    "PositionFrame",
    "ReturnToLaunch",
    "Speed",
    "SpeedValue",
    "Takeoff",
    "Waypoint",
    "dump_mission",
    "format_path",
    "from_mission_items",
    "load_mission",
    "parse_mission",
    "to_mission_items",
]
