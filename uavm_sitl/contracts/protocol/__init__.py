"""MAVLink contracts of the vehicle: the UAV-M dialect, frame conversions at the
MAVLink edge, PX4 flight-mode encoding and the parameter-value codec.

Everything here is I/O-free (the dialect module is generated once into a cache
directory, nothing else touches the file system or a socket).

- :mod:`.dialect`      ``load_dialect()``, ``dialect_xml_text()``
- :mod:`.frames`       ENU/FLU (inside) <-> NED/FRD (on MAVLink)
- :mod:`.enums`        the common.xml enum values both sides use (MAV_SEVERITY, MAV_STATE, ...)
- :mod:`.px4_modes`    ``Px4Mode`` and its custom_mode / DO_SET_MODE encodings
- :mod:`.param_codec`  registry ``Param`` <-> PARAM_VALUE / PARAM_SET fields
- :mod:`.param_wire`   exact value bytes through pymavlink messages
- errors: ``ProtocolError``, ``UnknownModeError`` (in :mod:`uavm_sitl.contracts.errors`)
"""

from uavm_sitl.contracts.errors import ProtocolError, UnknownModeError

__all__ = ["ProtocolError", "UnknownModeError"]
