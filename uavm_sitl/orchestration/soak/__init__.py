"""``uavm-sitl soak``: a vehicle at ``--speed max`` for a long simulated flight, every link watched.

What runs (all real processes and sockets on loopback):

- ``firmware-sim --speed max --env ENV --start hover --zenoh-delivery block``
  (:func:`uavm_sitl.orchestration.testing.running_vehicle`; lossless Zenoh, as the ``zenoh`` check needs);
- the **measuring pymavlink listener** of this process on the vehicle's GCS link (where
  the vehicle sends it), which asks for a few rates (:data:`REQUESTED_HZ`) with
  MAV_CMD_SET_MESSAGE_INTERVAL and is passive afterwards, so the link's streams are
  exactly the vehicle's defaults plus those requests;
- the **measuring Zenoh subscriber** of this process (:mod:`uavm_sitl.transport.zenoh_client`) on
  ``uavm/<sysid>/**``;
- the ground client ``uavm-gcs record`` on the API link (pymavlink tlog + its own Zenoh
  subscription into an MCAP file), for the whole run;
- ``uavm-gcs mission run`` (MAVSDK) over ``udpout`` to the API link's local port, in a
  loop: each loop is a new seeded mission (:func:`loop_mission`): fly 0.5-2.5 m west of
  home, move the end-effector, fly back, push the end-effector 0.2 m into the wall
  (``--env wall``) and pull it back. The vehicle answers MAVSDK at its address and
  keeps sending to the recorder (``firmware_sim.io.mavlink.link``).

Checks (:class:`SoakReport`), all in simulation time (``time_boot_ms``/``time_usec``
of the messages; a message without one takes the link's latest):

- ``exceptions``: no ``Traceback``/``ERROR``/``CRITICAL`` in any process's output,
  every process alive until it is stopped, exit codes 0 (each mission loop too), and
  the recorder never reported the vehicle lost;
- ``zenoh``: per key, sequence numbers contiguous from the first sample received to
  the last, ``step - seq`` constant, ``t == step * SIM_DT``, all keys ending at the same step;
- ``mavlink_rates``: every stream on the GCS link within :data:`RATE_TOLERANCE` of its
  configured rate over the run and in every whole window of ``--window-s``;
- ``mavlink_seq``: the GCS link's sequence numbers contiguous (nothing dropped);
- ``memory``: VmRSS growth of the vehicle and the recorder after the warm-up
  (:func:`rss_growth`) under :data:`RSS_GROWTH_LIMIT`.

The pure analysis (:class:`SeqTracker`, :class:`RateTracker`, :class:`ZenohKeyTracker`,
:func:`rate_result`, :func:`rss_growth`, :func:`error_lines`) has no I/O and no clock;
:func:`run_soak` does the I/O. Interface: :class:`SoakOptions` -> :func:`run_soak` ->
:class:`SoakReport` (``.passed``, ``.to_dict()``, ``.render()``).

One concept per module:

- :mod:`.config`      the thresholds, the requested rates and :class:`SoakOptions`
- :mod:`.sequence`    sequence-number contiguity (:class:`SeqTracker`)
- :mod:`.rates`       stream rates against the configured ones, overall and per window
- :mod:`.zenoh_keys`  one Zenoh key's seq, step and time consistency
- :mod:`.memory`      VmRSS growth after the warm-up
- :mod:`.outputs`     error lines and the recorder's summary in the processes' output
- :mod:`.missions`    the mission loops (one ``uavm-gcs mission run`` at a time)
- :mod:`.meters`      the pymavlink listener, the Zenoh subscriber, /proc, the recorder's tlog (I/O)
- :mod:`.checks`      each check, filling the report
- :mod:`.report`      :class:`SoakReport` and its JSON file
- :mod:`.run`         :func:`run_soak`: one soak run end to end

Its child processes' command lines, the recorder and stopping are :mod:`uavm_sitl.orchestration.processes`,
shared with the demo and the campaign's SITL cases.
"""

from uavm_sitl.orchestration.soak.config import (
    ERROR_PATTERN,
    EVENT_EXTRAS,
    MAX_SIM_S,
    MIN_SIM_S,
    MISSION_WALL_S,
    RATE_TOLERANCE,
    REQUESTED_HZ,
    RSS_GROWTH_LIMIT,
    STALL_WALL_S,
    WARMUP_FRACTION,
    SoakOptions,
    default_out,
)
from uavm_sitl.orchestration.soak.memory import RssResult, rss_growth
from uavm_sitl.orchestration.soak.meters import (
    MavlinkMeter,
    ZenohMeter,
    read_cpu_s,
    read_rss_kib,
    tlog_seq,
    zenoh_settle,
)
from uavm_sitl.orchestration.soak.missions import loop_mission
from uavm_sitl.orchestration.soak.outputs import error_lines
from uavm_sitl.orchestration.soak.rates import RateResult, RateTracker, expected_rates, rate_result
from uavm_sitl.orchestration.soak.report import SoakReport, check_json_path, write_json
from uavm_sitl.orchestration.soak.run import run_soak
from uavm_sitl.orchestration.soak.sequence import SeqTracker
from uavm_sitl.orchestration.soak.zenoh_keys import ZenohKeyTracker

__all__ = [
    "ERROR_PATTERN",
    "EVENT_EXTRAS",
    "MAX_SIM_S",
    "MIN_SIM_S",
    "MISSION_WALL_S",
    "RATE_TOLERANCE",
    "REQUESTED_HZ",
    "RSS_GROWTH_LIMIT",
    "STALL_WALL_S",
    "WARMUP_FRACTION",
    "MavlinkMeter",
    "RateResult",
    "RateTracker",
    "RssResult",
    "SeqTracker",
    "SoakOptions",
    "SoakReport",
    "ZenohKeyTracker",
    "ZenohMeter",
    "check_json_path",
    "default_out",
    "error_lines",
    "expected_rates",
    "loop_mission",
    "rate_result",
    "read_cpu_s",
    "read_rss_kib",
    "rss_growth",
    "run_soak",
    "tlog_seq",
    "write_json",
    "zenoh_settle",
]  # fmt: skip
