"""The MCAP writer's chunk index held as its serialized records: the same summary for a sixth of the memory.

An indexed MCAP file ends with a summary that holds one ChunkIndex record per
chunk, so its writer has to keep them until ``finish()``: the summary is
O(chunks). The ``mcap`` package's :class:`mcap.writer.Writer` keeps each as a
``ChunkIndex`` dataclass with a dict of message-index offsets per channel, about
1.6-2 kB per chunk in CPython; serialized, the same record is 77 + 10 x channels
bytes (about 270 bytes with the recorder's ~20 channels). ``uavm-gcs record``
closes about 3,500 chunks per simulated hour at ``--speed max`` (1 MiB chunks and
a flush a second), so this is ~6 MiB an hour as objects and ~0.9 MiB as bytes.

Interface:

- :class:`ChunkIndexRecords` -- a stand-in for the writer's list of ``ChunkIndex``:
  :meth:`~ChunkIndexRecords.append` serializes the record (``bytes``); iterating
  yields each record as an object whose ``write(builder)``
  puts the same bytes into the summary, so ``Writer.finish()`` writes a summary
  byte for byte identical to the one it writes from the objects;
- :func:`compact_chunk_index` (writer) -> bool: installs it in a writer that has
  not closed a chunk yet. This is the one place that touches the writer's
  private state (``Writer.__chunk_indices``, which ``__finalize_chunk`` appends
  to and ``finish`` iterates, mcap 1.x); if a release renames it, the writer is
  left as it is (correct files, more memory) and False is returned
  (``tests/unit/test_recorder_memory.py`` guards both the attribute and the bytes).
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

_WRITER_ATTRIBUTE = "_Writer__chunk_indices"  # mcap.writer.Writer's name-mangled list of ChunkIndex


class _SerializedRecord:
    """One record already in MCAP framing; ``write`` copies it into a ``RecordBuilder``."""

    __slots__ = ("data",)

    def __init__(self, data: bytes) -> None:
        self.data = data

    def write(self, stream: Any) -> None:
        stream.write(self.data)


class ChunkIndexRecords:
    """The chunk index records of one MCAP file, serialized as they come (append, len, iterate).

    One ``bytes`` per record (~270 bytes: CPython's small-object allocator, not
    the C heap): a single growing buffer would be re-allocated every ~12 % of
    growth and, as a large block that moves, pin the top of the heap.
    """

    def __init__(self) -> None:
        self._records: list[bytes] = []

    def append(self, index: Any) -> None:
        """Serialize one ``mcap.records.ChunkIndex`` (the object is not kept)."""
        from mcap.data_stream import RecordBuilder

        builder = RecordBuilder()
        index.write(builder)
        self._records.append(builder.end())

    def __len__(self) -> int:
        return len(self._records)

    def __iter__(self) -> Iterator[_SerializedRecord]:
        return (_SerializedRecord(record) for record in self._records)

    @property
    def nbytes(self) -> int:
        """Bytes of serialized records held."""
        return sum(len(record) for record in self._records)


def compact_chunk_index(writer: Any) -> bool:
    """Let ``writer`` (an ``mcap.writer.Writer`` before its first chunk) keep its chunk index serialized.

    True if installed; False, changing nothing, if the writer has no such list
    (another mcap release) or has already closed a chunk.
    """
    current = getattr(writer, _WRITER_ATTRIBUTE, None)
    if not isinstance(current, list) or current:
        return False
    setattr(writer, _WRITER_ATTRIBUTE, ChunkIndexRecords())
    return True
