"""The geodetic home of the vehicle and the local-tangent-plane conversion.

The local origin of {g} (ENU) is the home position, on the ground. The default is
DLR Oberpfaffenhofen, where the paper's aerial manipulator flew; ``firmware-sim
--home LAT,LON,ALT`` sets another (:func:`parse_home`). It is a command-line
option, not a parameter: a float32 parameter cannot hold a latitude to 1e-7 deg.

The conversion is the flat-earth (equirectangular) approximation on a sphere of
radius :data:`EARTH_RADIUS_M`, accurate to millimetres within the few kilometres a
SITL flight covers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from uavm_sitl.contracts.errors import UavmError

HOME_LAT_DEG = 48.0830
HOME_LON_DEG = 11.2780
HOME_ALT_AMSL_M = 590.0
EARTH_RADIUS_M = 6_371_000.0


@dataclass(frozen=True)
class Geodetic:
    """WGS-84 latitude and longitude (deg) and altitude above mean sea level (m)."""

    lat_deg: float
    lon_deg: float
    alt_amsl_m: float


@dataclass(frozen=True)
class Home:
    """The geodetic point at the origin of {g}."""

    lat_deg: float = HOME_LAT_DEG
    lon_deg: float = HOME_LON_DEG
    alt_amsl_m: float = HOME_ALT_AMSL_M

    def geodetic_from_enu(self, east: float, north: float, up: float) -> Geodetic:
        """The geodetic point of a local ENU position (m)."""
        lat = self.lat_deg + math.degrees(north / EARTH_RADIUS_M)
        lon = self.lon_deg + math.degrees(east / (EARTH_RADIUS_M * math.cos(math.radians(self.lat_deg))))
        return Geodetic(lat, lon, self.alt_amsl_m + up)

    def enu_from_geodetic(self, lat_deg: float, lon_deg: float, alt_amsl_m: float) -> tuple[float, float, float]:
        """The local ENU position (m) of a geodetic point (deg, deg, m AMSL)."""
        north = math.radians(lat_deg - self.lat_deg) * EARTH_RADIUS_M
        d_lon = (lon_deg - self.lon_deg + 180.0) % 360.0 - 180.0
        east = math.radians(d_lon) * EARTH_RADIUS_M * math.cos(math.radians(self.lat_deg))
        return (east, north, alt_amsl_m - self.alt_amsl_m)


def parse_home(text: str) -> Home:
    """``LAT,LON,ALT`` (deg, deg, m AMSL) as a :class:`Home`; UavmError saying what is wrong."""
    parts = text.split(",")
    if len(parts) != 3:
        raise UavmError(f"--home expects LAT,LON,ALT (deg, deg, m AMSL), got {text!r}")
    try:
        lat, lon, alt = (float(p) for p in parts)
    except ValueError:
        raise UavmError(f"--home expects three numbers LAT,LON,ALT, got {text!r}") from None
    if not (math.isfinite(lat) and -89.0 <= lat <= 89.0):  # the flat-earth map degenerates at the poles
        raise UavmError(f"--home latitude must be in [-89, 89] deg, got {lat}")
    if not (math.isfinite(lon) and -180.0 <= lon <= 180.0):
        raise UavmError(f"--home longitude must be in [-180, 180] deg, got {lon}")
    if not (math.isfinite(alt) and -500.0 <= alt <= 9000.0):
        raise UavmError(f"--home altitude must be in [-500, 9000] m AMSL, got {alt}")
    return Home(lat, lon, alt)
