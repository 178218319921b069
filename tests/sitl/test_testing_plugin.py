"""The ``uavm_vehicle`` pytest plugin as a user's project meets it: a separate pytest run of the README's example."""

from __future__ import annotations

import pytest

pytest_plugins = ["pytester"]

README_EXAMPLE = '''
import pytest
from pymavlink import mavutil

@pytest.mark.uavm_vehicle(env="wall", speed="max", params={"EE_KP_T": 150})
def test_my_gcs_sees_the_vehicle(uavm_vehicle):
    link = mavutil.mavlink_connection(uavm_vehicle.gcs_url)
    assert link.wait_heartbeat(timeout=10).get_srcSystem() == uavm_vehicle.system_id
'''


def test_the_readme_example_passes_and_cleans_up(pytester: pytest.Pytester) -> None:
    pytester.makepyfile(README_EXAMPLE + '''

seen = []

@pytest.mark.uavm_vehicle(start="ground", zenoh=False)
def test_settings_reach_the_vehicle(uavm_vehicle):
    seen.append(uavm_vehicle.process)
    assert "zenoh off" in uavm_vehicle.ready_line and uavm_vehicle.zenoh_endpoint == ""
    assert uavm_vehicle.api_url.startswith("udpin://127.0.0.1:")

def test_the_vehicle_was_stopped():
    assert seen and seen[0].poll() is not None
''')
    result = pytester.runpytest_subprocess("-p", "no:cacheprovider", "-q")
    result.assert_outcomes(passed=3)


def test_a_bad_parameter_fails_the_setup_with_the_registry_reason(pytester: pytest.Pytester) -> None:
    pytester.makepyfile('''
import pytest

@pytest.mark.uavm_vehicle(params={"EE_KP_TT": 1})
def test_never_runs(uavm_vehicle):
    pass
''')
    result = pytester.runpytest_subprocess("-p", "no:cacheprovider", "-q")
    result.assert_outcomes(errors=1)
    result.stdout.fnmatch_lines(["*unknown parameter 'EE_KP_TT' (did you mean EE_KP_T?)*"])
