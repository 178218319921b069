"""The generated dialect, built once per session into a private cache directory."""

from __future__ import annotations

import os
from collections.abc import Iterator
from types import ModuleType

import pytest

from uavm_sitl.contracts.protocol import dialect as dialect_mod


@pytest.fixture(scope="session")
def dialect(tmp_path_factory: pytest.TempPathFactory) -> Iterator[ModuleType]:
    saved = os.environ.get("UAVM_MAVLINK_CACHE")
    os.environ["UAVM_MAVLINK_CACHE"] = str(tmp_path_factory.mktemp("mavlink-cache"))
    dialect_mod.load_dialect.cache_clear()
    try:
        yield dialect_mod.load_dialect()
    finally:
        if saved is None:
            os.environ.pop("UAVM_MAVLINK_CACHE", None)
        else:
            os.environ["UAVM_MAVLINK_CACHE"] = saved


@pytest.fixture()
def mav(dialect: ModuleType) -> object:
    """A MAVLink 2 codec as the vehicle (sysid 1, compid 1), writing nowhere."""
    return dialect.MAVLink(None, srcSystem=1, srcComponent=1)
