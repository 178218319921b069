"""``uavm-gcs record``: MAVLink + Zenoh into an MCAP file and a tlog.

``uavm-gcs record --out flight.mcap [--duration S] [--until-disarmed] [--until-exit [S]]
[--rate MSG=HZ ...] [--flush S] [--force] [--json]`` listens on ``--connect`` (default
``udpin://0.0.0.0:14540``, the API link of instance 0; ``udpin://0.0.0.0:14550`` is
the GCS link, where a recorder leaves the API link to MAVSDK) with the project's
MAVLink dialect, so ``UAVM_*`` messages decode. It is passive: it sends nothing
unless ``--rate`` asks the vehicle for a message rate (MAV_CMD_SET_MESSAGE_INTERVAL,
sent again after each vehicle restart), and on a link it opens (``udpout://``,
``tcpout://``) a HEARTBEAT of type GENERIC once per wall second, as ``monitor`` does, so
that the vehicle learns where to send (never type GCS: that would arm the vehicle's
GCS-link-loss failsafe for when the recorder quits). The first HEARTBEAT of an autopilot gives the
vehicle's system id, and with it its Zenoh endpoint (``--zenoh`` overrides it), where
the recorder subscribes to ``uavm/<sysid>/**``. What goes where: :mod:`gcs.recording`.

It prints where it records, one line when the vehicle is found and when the Zenoh
samples arrive steadily (``zenoh: receiving ... from seq N``, printed 100 samples
after the join: from then on every step is recorded), one per vehicle
restart, and at the end a one-line summary (``--json``: the summary as JSON):
simulated seconds recorded, MAVLink messages, Zenoh samples per key and the
samples dropped (gaps in the sequence numbers; samples before the recorder joined
are not counted as dropped, the ``joined`` seq says where it joined, and a gap in
the first 100 samples after a join, zenoh settling the new subscription, is counted
apart as ``join_skipped``).

Stops: Ctrl-C or SIGTERM (the normal way: exit code 0, both files complete; a
second Ctrl-C aborts, the files are still closed), ``--duration S`` (S seconds of
the vehicle's simulation time, its ``time_boot_ms``, summed over restarts; the
recorder then waits up to 1 s of wall time for the Zenoh samples of the same
span), ``--until-disarmed`` (the vehicle's HEARTBEAT goes from armed to disarmed),
``--until-exit [S]`` (no MAVLink for S wall seconds, default 2, once the vehicle was
seen). No vehicle heartbeat within ``--timeout``: exit 2 and nothing is left behind.

A vehicle silent for 3 s of wall time (killed, unplugged) is reported once on stderr
("lost the vehicle"), and both files are flushed at that moment; the recorder keeps
recording, so a vehicle that comes back is recorded too ("heard again"), and the
summary counts the losses (``link_losses``).

The vehicle may restart while recording: its clock going back (or a Zenoh sequence
number going back) starts a new run, the Zenoh subscription is renewed at once, and
log time continues (see :mod:`gcs.recording`).

Cost, measured on the project's 2-core machine: the recorder takes about 0.15 CPU
seconds per simulated second when the vehicle batches its Zenoh samples (``--speed``
5 and more) and 0.35 at 1x (a Python callback per sample and key, of which a bare
zenoh subscriber costs 0.16); files grow by about 15 MB (MCAP) and 0.8 MB (tlog) per
simulated minute. The vehicle's Zenoh publishers block rather than drop, so a
recorder that cannot keep up slows the simulation down instead of losing samples.
Memory is bounded over a long recording (about 100 MiB resident; +0.7 to +5.7 % over
one-hour soaks at ``--speed max``, see docs/reliability.md): at most
:data:`INBOX_LIMIT` items wait for the writer (:class:`Inbox`), the MCAP summary's
chunk index grows by ~1 MiB per simulated hour at ``--speed max``
(:mod:`gcs.mcap_index`), and the C heap freed by the writer and the link threads
goes back to the OS after each flush (:func:`release_free_memory`).

The report of a recording (figures, metrics.json) needs the vehicle's model, so it is an
orchestration command: ``uavm-sitl report RECORDING --out DIR``; ``uavm-gcs report`` says so.

Modules
-------
- :mod:`~gcs.record.cli` -- :func:`register` (the sub-parsers), :func:`run_record`, the signals;
- :mod:`~gcs.record.options` -- :class:`RecordOptions` from the command line;
- :mod:`~gcs.record.inbox` -- :class:`Inbox`, the bounded queue between the threads;
- :mod:`~gcs.record.mavlink_link` -- :func:`open_mavlink`, :class:`MavlinkReader` (its thread);
- :mod:`~gcs.record.zenoh_feed` -- :class:`ZenohFeed` (the subscription's thread);
- :mod:`~gcs.record.recorder` -- :class:`Recorder`, the writing loop and the stops;
- :mod:`~gcs.record.vehicle` -- :class:`ArmingWatch` and the vehicle's counters;
- :mod:`~gcs.record.summary` -- :func:`summary_line`; :mod:`~gcs.record.memory` -- :func:`release_free_memory`.
"""

from __future__ import annotations

from gcs.errors import LINK_LOSS_S
from gcs.record.cli import (
    register,
    run_record,
)
from gcs.record.inbox import (
    INBOX_LIMIT,
    WAKE_ITEMS,
    Inbox,
)
from gcs.record.mavlink_link import (
    RECORDER_COMPID,
    RECORDER_SYSID,
    UDP_RECEIVE_BUFFER,
    MavlinkReader,
    open_mavlink,
)
from gcs.record.memory import (
    release_free_memory,
)
from gcs.record.options import (
    DEFAULT_EXIT_SILENCE_S,
    DEFAULT_FLUSH_S,
    RecordOptions,
    options_from_args,
    output_paths,
    parse_rates,
)
from gcs.record.recorder import (
    BURST_ITEMS,
    POLL_S,
    TAKE_ITEMS,
    ZENOH_CATCH_UP_S,
    Recorder,
)
from gcs.record.summary import (
    summary_line,
)
from gcs.record.vehicle import (
    ArmingWatch,
)
from gcs.record.zenoh_feed import (
    ZENOH_RETRY_S,
    ZenohFeed,
)

__all__ = [
    "BURST_ITEMS",
    "DEFAULT_EXIT_SILENCE_S",
    "DEFAULT_FLUSH_S",
    "INBOX_LIMIT",
    "LINK_LOSS_S",
    "POLL_S",
    "RECORDER_COMPID",
    "RECORDER_SYSID",
    "TAKE_ITEMS",
    "UDP_RECEIVE_BUFFER",
    "WAKE_ITEMS",
    "ZENOH_CATCH_UP_S",
    "ZENOH_RETRY_S",
    "ArmingWatch",
    "Inbox",
    "MavlinkReader",
    "RecordOptions",
    "Recorder",
    "ZenohFeed",
    "open_mavlink",
    "options_from_args",
    "output_paths",
    "parse_rates",
    "register",
    "release_free_memory",
    "run_record",
    "summary_line",
]
