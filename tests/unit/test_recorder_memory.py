"""What ``uavm-gcs record`` keeps in memory over a long recording, without a vehicle.

Three things grew the recorder by 6-10 MiB an hour in the one-hour soak: the MCAP
writer's chunk index (one object of ~1.6 kB per chunk, kept until the summary is
written), the backlog between the link threads and the writer (up to 200,000
samples, whose arenas CPython keeps after it drains), and the C heap pages glibc
keeps after transient blocks are freed. Python memory is counted with
``tracemalloc`` (bytes allocated, deterministic), the C heap's with
/proc/self/status; never with time.
"""

from __future__ import annotations

import io
import threading
import tracemalloc
from pathlib import Path
from typing import Any

import pytest
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

import gcs.record.memory
import gcs.record.recorder
from gcs.mcap_index import ChunkIndexRecords, compact_chunk_index
from gcs.record import LINK_LOSS_S, Inbox, Recorder, RecordOptions, ZenohFeed, release_free_memory
from gcs.recording import RecordingWriter, read_recording
from uavm_sitl.contracts.protocol.zenoh_schema import Kind, decode, encode

from .test_recording import _d, _received, _samples, _telemetry


# --- the chunk index -----------------------------------------------------------------------------
def _mcap_bytes(compact: bool, chunks: int) -> bytes:
    """An MCAP file of ``chunks`` chunks over three channels, written by mcap's own Writer."""
    out = io.BytesIO()
    writer = Writer(out, chunk_size=1 << 20, compression=CompressionType.ZSTD)
    if compact:
        assert compact_chunk_index(writer)  # fails if an mcap release renames the writer's private list
    writer.start(profile="", library="test")
    schema = writer.register_schema("s", "jsonschema", b"{}")
    channels = [writer.register_channel(f"/t{i}", "json", schema) for i in range(3)]
    for k in range(chunks):
        for i, channel in enumerate(channels[: 1 + k % 3]):  # chunks with 1, 2 and 3 channels
            writer.add_message(channel, k * 1000 + i, b'{"k":%d}' % k, k, k)
        writer.flush()
    writer.finish()
    return out.getvalue()


def test_the_compact_chunk_index_writes_the_same_file_byte_for_byte() -> None:
    compact, plain = _mcap_bytes(True, 25), _mcap_bytes(False, 25)
    assert compact == plain
    summary = make_reader(io.BytesIO(compact)).get_summary()
    assert summary is not None and summary.statistics is not None
    assert len(summary.chunk_indexes) == summary.statistics.chunk_count == 25
    assert [len(c.message_index_offsets) for c in summary.chunk_indexes[:3]] == [1, 2, 3]


def test_the_compact_chunk_index_is_installed_only_in_a_fresh_writer() -> None:
    writer = Writer(io.BytesIO())
    writer.start()
    assert compact_chunk_index(writer)
    assert not compact_chunk_index(writer)  # already compact: left as it is
    records = ChunkIndexRecords()
    assert len(records) == 0 and list(records) == [] and records.nbytes == 0


def _chunk(writer: RecordingWriter, k: int, telemetry: list[Any]) -> None:
    """One chunk with a message on each of the 7 channels."""
    for msg in telemetry:
        writer.mavlink(msg, k * 1_000_000, k)
    for sample in _samples(k):
        writer.zenoh(sample, 7, k * 1_000_000, k)
    writer.flush()


def test_the_recording_writer_keeps_a_few_hundred_bytes_per_chunk(tmp_path: Path) -> None:
    """A ChunkIndex object with its dicts was ~880 bytes at 7 channels (~1.6 kB at the soak's ~20): 5 MiB an hour."""
    path = tmp_path / "long.mcap"
    writer = RecordingWriter(path, path.with_suffix(".tlog"), {"connect": "udpin://127.0.0.1:1"})
    telemetry = _telemetry(0)
    try:
        for k in range(20):  # channels, schemas and buffers exist from here on
            _chunk(writer, k, telemetry)
        tracemalloc.start()
        try:
            before = tracemalloc.get_traced_memory()[0]
            for k in range(20, 220):
                _chunk(writer, k, telemetry)
            per_chunk = (tracemalloc.get_traced_memory()[0] - before) / 200
        finally:
            tracemalloc.stop()
    finally:
        writer.close()
    assert per_chunk < 300  # the serialized record (77 + 10 x 7 channels = 147 bytes) as a bytes object
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None and len(summary.chunk_indexes) == 220


# --- the backlog -----------------------------------------------------------------------------------
def _zenoh_items(count: int) -> list[tuple[Any, ...]]:
    """Inbox items as the Zenoh callback makes them: decoded samples of 50-step payloads, like --speed max."""
    items: list[tuple[Any, ...]] = []
    for seq0 in range(0, count, 50):
        payload = encode(Kind.PASSIVITY, seq0, [(k, k * 1e-3, 0.1, 0.2, 0.0, 0.0, 1.0, 2.0, 3.0, 4.0, False, True)
                                                for k in range(seq0, seq0 + 50)])  # fmt: skip
        items.extend((1, 1_700_000_000_000_000_000 + seq0, 1, 7, sample) for sample in decode(payload))
    return items[:count]


def _wait_until_held_back(inbox: Inbox, producer: threading.Thread) -> None:
    """Until the producer waits in put_zenoh; fails if it finished instead (nothing held it back)."""
    while inbox.producers_waiting == 0:
        assert producer.is_alive(), "put_zenoh returned although the inbox was full"
        producer.join(0.001)


def test_a_backlog_of_zenoh_samples_is_held_to_about_a_mebibyte(tmp_path: Path) -> None:
    """The recorder's own inbox: a writer that stops taking holds back the Zenoh callback, not 200,000 samples."""
    options = RecordOptions(mcap=tmp_path / "r.mcap", tlog=tmp_path / "r.tlog", connect="udpin://127.0.0.1:9",
                            pymavlink_url="udpin:127.0.0.1:9", timeout_s=1.0)  # fmt: skip
    recorder = Recorder(options, conn=None, writer=None, out=lambda text: None)  # type: ignore[arg-type]
    inbox = recorder.inbox
    items = _zenoh_items(20_000)
    done: list[int] = []

    def callback() -> None:  # the zenoh thread: one put per sample
        for item in items:
            inbox.put_zenoh(item)
        done.append(len(items))

    tracemalloc.start()
    try:
        per_item = _bytes_per_item(1000)
        producer = threading.Thread(target=callback, daemon=True)
        producer.start()
        try:
            _wait_until_held_back(inbox, producer)
            queued = len(inbox)
            inbox.put((0, 0, "a MAVLink message"))  # UDP cannot wait: taken even now
            assert len(inbox) == queued + 1 and inbox.producers_waiting == 1
        finally:
            inbox.close()  # lets the callback finish
            producer.join(10.0)
    finally:
        tracemalloc.stop()
        recorder.zenoh.close()
    assert not producer.is_alive() and done == [len(items)]
    assert queued == inbox.limit and 400 < per_item < 700
    assert queued * per_item < 1.5 * 2**20  # a full inbox; it was 200,000 items, ~100 MiB


def test_a_stop_waits_for_the_zenoh_span_still_held_upstream(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """With a bounded inbox, a writer that is behind leaves Zenoh samples in zenoh: a stop writes them up to its time."""
    monkeypatch.setattr(gcs.record.recorder, "ZENOH_CATCH_UP_S", 600.0)  # the wall-time safety net, out of the way
    path = tmp_path / "stop.mcap"
    writer = RecordingWriter(path, path.with_suffix(".tlog"), {"connect": "udpin://127.0.0.1:1"})
    options = RecordOptions(mcap=path, tlog=path.with_suffix(".tlog"), connect="udpin://127.0.0.1:9",
                            pymavlink_url="udpin:127.0.0.1:9", timeout_s=1.0)  # fmt: skip
    recorder = Recorder(options, conn=None, writer=writer, out=lambda text: None)
    inbox = recorder.inbox

    def zenoh(steps: range) -> list[tuple[Any, ...]]:
        return [(1, 1_700_000_000_000_000_000, 1, 7, sample) for k in steps for sample in _samples(k)]

    upstream = iter([zenoh(range(k, k + 10)) for k in range(60, 200, 10)])  # steps 60..199, 10 per arrival

    def arrive_while_the_writer_waits(timeout_s: float) -> None:  # instead of waiting: the next put lands
        for item in next(upstream, []):
            inbox.put_zenoh(item)

    try:
        recorder.vehicle.sysid = 7
        for item in zenoh(range(60)):
            inbox.put_zenoh(item)
        inbox.put((0, 1_700_000_000_000_000_000, _received(_d.MAVLink_attitude_message(100, 0, 0, 0, 0, 0, 0))[0]))
        recorder.reader.heard[7] = gcs.record.recorder.time.monotonic()  # the reader just received it
        monkeypatch.setattr(inbox, "wait", arrive_while_the_writer_waits)
        recorder.request_stop("SIGINT")
        recorder._catch_up_zenoh()
        inbox.close()
        recorder._drain()
    finally:
        recorder.zenoh.close()
        writer.close(recorder.summary())
    recording = read_recording(path)
    for topic in ("uavm/7/arm/wrench", "uavm/7/arm/command_wrench", "uavm/7/passivity"):
        assert [m.data["step"] for m in recording.topic(topic)] == list(range(101)), topic  # to 100 ms, no later
    assert recording.count("/mavlink/ATTITUDE") == 1 and recording.summary()["zenoh_dropped"] == 0


def _bytes_per_item(count: int) -> float:
    """Traced bytes one Zenoh inbox item holds (tuple, wall time, sample and its fields), tracemalloc running."""
    before = tracemalloc.get_traced_memory()[0]
    items = _zenoh_items(count)
    per_item = (tracemalloc.get_traced_memory()[0] - before) / len(items)
    del items
    return per_item


def test_taking_from_a_full_inbox_lets_the_held_back_callback_go_on_in_order() -> None:
    inbox = Inbox(limit=4, wake_items=1)
    for i in range(4):
        inbox.put_zenoh(("z", i))
    producer = threading.Thread(target=inbox.put_zenoh, args=(("z", 4),), daemon=True)
    producer.start()
    _wait_until_held_back(inbox, producer)
    assert inbox.take(2) == [("z", 0), ("z", 1)]
    producer.join(10.0)
    assert not producer.is_alive() and inbox.producers_waiting == 0
    assert inbox.take(10) == [("z", 2), ("z", 3), ("z", 4)] and inbox.take(10) == []


def test_an_idle_writer_is_woken_by_a_batch_of_items() -> None:
    inbox = Inbox(limit=100, wake_items=3)
    waiter = threading.Thread(target=inbox.wait, args=(600.0,), daemon=True)
    waiter.start()
    for i in range(3):
        inbox.put(("m", i))
    waiter.join(60.0)  # woken by the third item, long before its own timeout
    assert not waiter.is_alive() and len(inbox) == 3


def test_a_closed_inbox_holds_nothing_back() -> None:
    inbox = Inbox(limit=1, wake_items=1)
    inbox.close()
    for i in range(3):
        inbox.put_zenoh(("z", i))  # would wait for ever on an open, full inbox
    inbox.wait(600.0)  # returns at once
    assert inbox.take(10) == [("z", 0), ("z", 1), ("z", 2)]
    with pytest.raises(ValueError, match="wake_items"):
        Inbox(limit=10, wake_items=11)


class _HeldSubscription:
    """A subscription whose close waits for its callback, which waits for the writer: the writer resubscribes meanwhile."""

    def __init__(self) -> None:
        self.feed: ZenohFeed | None = None
        self.writer_done: bool | None = None

    def close(self) -> None:
        assert self.feed is not None
        writer = threading.Thread(target=self.feed.subscribe, args=("tcp/127.0.0.1:3", 7), daemon=True)
        writer.start()
        writer.join(10.0)  # only a safety net: the writer waits for nothing but the feed's lock
        self.writer_done = not writer.is_alive()


class _OpenSubscription:
    def close(self) -> None:
        pass


def test_a_subscription_superseded_while_it_opened_is_closed_without_the_feeds_lock(monkeypatch: pytest.MonkeyPatch) -> None:
    """Closing waits for a held-back callback, that callback for the writer, and the writer, resubscribing
    after another vehicle restart, for the feed's lock: closed under the lock, the three waited for ever."""
    from uavm_sitl.transport import zenoh_client

    opened: list[str] = []
    superseded = _HeldSubscription()
    latest = threading.Event()

    def fake_subscribe(endpoint: str, sysid: int, on_sample: Any, **kwargs: Any) -> Any:
        opened.append(endpoint)
        if len(opened) > 1:
            latest.set()
            return _OpenSubscription()
        assert superseded.feed is not None
        superseded.feed.subscribe("tcp/127.0.0.1:2", sysid)  # the vehicle restarted while this one opened
        return superseded

    monkeypatch.setattr(zenoh_client, "subscribe", fake_subscribe)  # before the feed's thread imports it
    feed = superseded.feed = ZenohFeed(Inbox())
    try:
        feed.subscribe("tcp/127.0.0.1:1", 7)
        assert latest.wait(10.0), opened
    finally:
        feed.close()
    assert superseded.writer_done is True
    assert opened == ["tcp/127.0.0.1:1", "tcp/127.0.0.1:3"]  # the writer's latest want, after the superseded one


# --- the C heap ------------------------------------------------------------------------------------
def _rss_anon_kib() -> int:
    with open("/proc/self/status") as status:
        for line in status:
            if line.startswith("RssAnon:"):
                return int(line.split()[1])
    raise AssertionError("no RssAnon in /proc/self/status")


@pytest.mark.skipif(gcs.record.memory._MALLOC_TRIM is None or not Path("/proc/self/status").exists(),
                    reason="glibc's malloc_trim and /proc are Linux/glibc only")  # fmt: skip
def test_freed_c_heap_memory_stays_resident_until_it_is_released() -> None:
    blocks = [bytes(4000) + bytes([i % 256]) for i in range(4000)]  # 16 MB from malloc (> 512 B: not pymalloc)
    above = bytes(4000) + b"x"  # a live block after them: the heap's top cannot shrink past it
    full = _rss_anon_kib()
    del blocks
    freed = _rss_anon_kib()
    assert freed > full - 4096  # free, but glibc keeps the pages: this is what crept up in the soak
    assert release_free_memory()
    assert _rss_anon_kib() < freed - 12 * 1024 and len(above) == 4001


class _CountingWriter:
    def __init__(self) -> None:
        self.flushes = 0

    def flush(self) -> None:
        self.flushes += 1


def test_every_recorder_flush_releases_free_memory(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    releases: list[bool] = []
    monkeypatch.setattr(gcs.record.recorder, "release_free_memory", lambda: releases.append(True) or True)
    options = RecordOptions(mcap=tmp_path / "r.mcap", tlog=tmp_path / "r.tlog", connect="udpin://127.0.0.1:9",
                            pymavlink_url="udpin:127.0.0.1:9", timeout_s=1.0)  # fmt: skip
    writer = _CountingWriter()
    recorder = Recorder(options, conn=None, writer=writer, out=lambda text: None)  # type: ignore[arg-type]
    try:
        recorder.vehicle.sysid, recorder.vehicle.last_mav_wall = 5, 100.0
        recorder._check_stops(100.0 + LINK_LOSS_S)  # the vehicle lost: the recording so far is flushed
        assert writer.flushes == 1 and releases == [True]
    finally:
        recorder.zenoh.close()
