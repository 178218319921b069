"""``uavm-gcs recover BROKEN.mcap [--out FIXED.mcap] [--force]``: an indexed MCAP from a recording cut short.

A recorder killed with SIGKILL (or a disk that filled up) leaves its MCAP without the
summary and footer that :meth:`gcs.recording.RecordingWriter.close` writes: every chunk
flushed before the kill is there (:mod:`gcs.recording`, crash safety), and a streaming
reader (:func:`gcs.recording.read_recording`, hence ``uavm-sitl report``) reads it, but
an indexed reader (``mcap.reader.make_reader(f).iter_messages()``, ``mcap info``,
Foxglove's seeking) raises on the missing footer. ``recover`` reads the file as a
stream up to its first incomplete record and writes every record read (header,
schemas, channels, messages, metadata, attachments, in their order) with the ``mcap``
library's writer (zstd chunks of :data:`gcs.recording.CHUNK_SIZE`), which adds chunk
indexes, statistics, the summary and the footer. What the kill cut (the last,
incomplete chunk) stays lost, as it is for the streaming reader. A metadata record
``uavm.recovered`` says from which file, whether it was complete, how many messages
were kept and why reading stopped.

The output (default: BROKEN's name with ``.recovered.mcap``) is written beside it under a
temporary name and renamed when complete. Exit 0 with one line of what was recovered;
2 with one line if BROKEN is not an MCAP file, or OUT exists (without ``--force``) or is
BROKEN. A complete file is rewritten as well (an identical set of messages).

Interface: :func:`recover` ``(source, target) -> Recovered``; :func:`register` (the
sub-command, registered by :mod:`gcs.cli`).
"""

from __future__ import annotations

import argparse
import os
import struct
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

from gcs.derived_file import derived_target
from gcs.mcap_index import compact_chunk_index
from gcs.recording import CHUNK_SIZE
from uavm_sitl.contracts.errors import UavmError

META_RECOVERED = "uavm.recovered"


@dataclass(frozen=True)
class Recovered:
    """What :func:`recover` wrote: messages, channels, metadata records kept; whether the source was complete."""

    target: Path
    messages: int
    channels: int
    metadata: int
    complete: bool
    stopped: str | None  # why reading stopped early (None: at the footer, or at the end of the data)


class _Copier:
    """Writes the records of one MCAP stream into an ``mcap.writer.Writer``, ids renumbered by the writer."""

    def __init__(self, out: IO[bytes]) -> None:
        self._out = out
        self.writer: Any = None
        self._schemas: dict[int, int] = {}
        self._channels: dict[int, int] = {}
        self.messages = self.metadata = 0
        self.complete = False

    def record(self, record: Any) -> None:
        from mcap.records import Attachment, Channel, Footer, Header, Message, Metadata, Schema

        if isinstance(record, Header):
            self._start(record.profile, record.library)
        elif self.writer is None:
            return  # nothing before the header (the stream reader checks the magic)
        elif isinstance(record, Message):
            channel = self._channels.get(record.channel_id)
            if channel is not None:
                self.writer.add_message(channel, record.log_time, record.data, record.publish_time, record.sequence)
                self.messages += 1
        elif isinstance(record, Schema) and record.id not in self._schemas:  # a complete file repeats them in its summary
            self._schemas[record.id] = self.writer.register_schema(record.name, record.encoding, record.data)
        elif isinstance(record, Channel) and record.id not in self._channels:
            schema = self._schemas.get(record.schema_id, 0)
            self._channels[record.id] = self.writer.register_channel(record.topic, record.message_encoding, schema,
                                                                     dict(record.metadata))  # fmt: skip
        elif isinstance(record, Metadata):
            self.writer.add_metadata(record.name, dict(record.metadata))
            self.metadata += 1
        elif isinstance(record, Attachment):
            self.writer.add_attachment(record.create_time, record.log_time, record.name, record.media_type, record.data)
        elif isinstance(record, Footer):
            self.complete = True
        # the rest (message and chunk indexes, statistics, summary offsets, data end) the writer makes anew

    def _start(self, profile: str, library: str) -> None:
        from mcap.writer import CompressionType, Writer

        self.writer = Writer(self._out, chunk_size=CHUNK_SIZE, compression=CompressionType.ZSTD)
        compact_chunk_index(self.writer)
        self.writer.start(profile=profile, library=library)

    @property
    def channels(self) -> int:
        return len(self._channels)


def _copy(source: Path, stream: IO[bytes], copier: _Copier) -> str | None:
    """Copy every readable record of ``source``; the reason reading stopped early, or None."""
    from mcap.exceptions import InvalidMagic, McapError
    from mcap.stream_reader import StreamReader

    try:
        for record in StreamReader(stream).records:
            copier.record(record)
    except InvalidMagic:
        if copier.writer is None:
            raise UavmError(f"{source} is not an MCAP file") from None
        return "bad magic at the end"
    except (McapError, struct.error, EOFError, ValueError) as exc:  # a record cut short
        return f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
    except OSError:
        raise
    except Exception as exc:
        return f"{type(exc).__name__}: {exc}"
    return None


def recover(source: Path, target: Path) -> Recovered:
    """Write ``target``: the readable records of the MCAP file ``source`` with a summary and footer (see above)."""
    fd, temporary = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".part", dir=target.parent)
    try:
        with open(source, "rb") as stream, os.fdopen(fd, "wb") as out:
            copier = _Copier(out)
            stopped = _copy(source, stream, copier)
            if copier.writer is None:
                raise UavmError(f"{source} is not an MCAP file (no header record)")
            copier.writer.add_metadata(META_RECOVERED, {
                "source": source.name, "complete": str(copier.complete).lower(), "messages": str(copier.messages),
                "stopped": stopped or "",
            })  # fmt: skip
            copier.writer.finish()
        os.replace(temporary, target)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
    return Recovered(target, copier.messages, copier.channels, copier.metadata, copier.complete, stopped)


# --- command line ---------------------------------------------------------------------------
def register(subparsers: Any, common: argparse.ArgumentParser) -> None:
    """Add ``recover`` (it talks to no vehicle: ``common``'s options are taken, as every command does, and unused)."""
    p = subparsers.add_parser(
        "recover", parents=[common], help="rewrite an MCAP recording cut short (kill -9) as a complete, indexed file",
        description="Read an MCAP recording up to its first incomplete record and write what it holds to a new file "
        "with a summary and footer, so that indexed readers (mcap, Foxglove) open it.",
    )  # fmt: skip
    p.add_argument("recording", type=Path, metavar="BROKEN.mcap", help="the recording to recover")
    p.add_argument("--out", type=Path, metavar="FIXED.mcap", help="where to write it (default BROKEN.recovered.mcap)")
    p.add_argument("--force", action="store_true", help="overwrite --out if it exists")
    p.set_defaults(run=run_recover)


def run_recover(args: argparse.Namespace) -> int:
    source: Path = args.recording
    target: Path = args.out if args.out is not None else source.with_name(f"{source.stem}.recovered.mcap")
    derived_target(source, target, args.force)
    try:
        done = recover(source, target)
    except OSError as exc:
        raise UavmError(f"recover {source} -> {target}: {exc.strerror or exc}") from None
    state = "was complete" if done.complete else f"was cut short ({done.stopped or 'no footer'})"
    print(f"uavm-gcs recover: {source} {state}; wrote {target}: {done.messages} messages on {done.channels} channels, "
          f"{done.metadata} metadata records, with summary and footer")  # fmt: skip
    return 0
