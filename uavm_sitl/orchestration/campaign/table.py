"""A campaign's results: one row per case, appended to ``results.csv`` as cases finish, mirrored in ``results.parquet``.

``results.csv`` is the record: each row is written, flushed and fsync'ed as its case
finishes, so a campaign killed at any moment keeps every case it finished (a line cut by the
kill is dropped when the table is opened again). ``results.parquet`` (pyarrow) is the same
table, typed, rewritten whole (to a temporary file, then renamed) after each batch of
finished cases and whenever the table is opened. Floats are written exactly (``repr``),
so a row read back is bit for bit the row written.

Columns: :data:`CASE_COLUMNS` (what the case is, how it ended, where it ran), the
parameters the campaign sets (each its registry type; every case has each value), then
:data:`~uavm_sitl.orchestration.campaign.metrics_columns.METRIC_COLUMNS`.

Interface: :class:`ResultTable` ``(out, param_names, resume)`` (``rows``, ``done()``,
``append(rows)``); :func:`read_rows` ``(folder)``; :data:`CSV_NAME`, :data:`PARQUET_NAME`.
"""

from __future__ import annotations

import csv
import io
import math
import os
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from uavm_sitl.contracts.errors import UavmError
from uavm_sitl.contracts.params import PARAMETERS
from uavm_sitl.orchestration.campaign.metrics_columns import METRIC_COLUMNS

CSV_NAME = "results.csv"
PARQUET_NAME = "results.parquet"

CASE_COLUMNS: dict[str, str] = {
    "case_id": "str",  # the hash of the case (flight, duration, parameters)
    "code_version": "str",  # of the code that flew it (cases.code_version)
    "index": "int",  # its place in the campaign file's order
    "flight": "str",  # scenario name, or sitl:<mission>
    "duration_s": "float",
    "status": "str",  # ok, diverged, failed
    "error": "str",
    "case_wall_s": "float",  # wall seconds of the case on its worker
    "worker": "str",  # NODE/PID
}
FINAL_STATUSES = frozenset({"ok", "diverged", "failed"})


def column_type(name: str) -> str:
    """The type of a column: a case column, a metric, a parameter (its registry type), else text."""
    if name in CASE_COLUMNS:
        return CASE_COLUMNS[name]
    if name in METRIC_COLUMNS:
        return METRIC_COLUMNS[name]
    spec = PARAMETERS.get(name)
    return "str" if spec is None else spec.type


def _text(value: object) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)
    return str(value)


def _value(text: str, kind: str) -> object:
    if text == "":
        return None
    if kind == "float":
        return float(text)
    if kind == "int":
        return int(text)
    if kind == "bool":
        return text == "True"
    return text


class ResultTable:
    """The table of a campaign in ``out``: ``rows`` read back (``resume``) or none, new rows appended."""

    def __init__(self, out: Path, param_names: Iterable[str], resume: bool) -> None:
        self.out = out
        self.csv_path, self.parquet_path = out / CSV_NAME, out / PARQUET_NAME
        exists = self.csv_path.exists()
        if exists and not resume:
            raise UavmError(f"{out} already holds a campaign's results ({CSV_NAME}): --resume continues it, or choose another --out")
        self.rows: list[dict[str, Any]] = read_rows(out) if exists else []
        known = [c for row in self.rows for c in row]
        params = list(dict.fromkeys([*param_names, *(c for c in known if c in PARAMETERS)]))
        extra = [c for c in dict.fromkeys(known) if c not in CASE_COLUMNS and c not in METRIC_COLUMNS and c not in params]
        self.columns = [*CASE_COLUMNS, *params, *extra, *METRIC_COLUMNS]
        for row in self.rows:  # a parameter the earlier rows did not set flew at its default
            for name in params:
                row.setdefault(name, PARAMETERS[name].default)
        self._rewrite_csv()
        self._write_parquet()

    def done(self) -> set[tuple[str, str]]:
        """(case_id, code_version) of every finished case."""
        return {(r["case_id"], r["code_version"]) for r in self.rows if r.get("status") in FINAL_STATUSES}

    def append(self, rows: list[dict[str, Any]]) -> None:
        """Write ``rows`` at the end of the CSV (flushed and synced), then the Parquet file."""
        if not rows:
            return
        with self.csv_path.open("a", newline="", encoding="utf-8") as stream:
            writer = csv.writer(stream)
            for row in rows:
                writer.writerow([_text(row.get(c)) for c in self.columns])
            stream.flush()
            os.fsync(stream.fileno())
        self.rows.extend(rows)
        self._write_parquet()

    def _rewrite_csv(self) -> None:
        buffer = io.StringIO()
        writer = csv.writer(buffer)
        writer.writerow(self.columns)
        for row in self.rows:
            writer.writerow([_text(row.get(c)) for c in self.columns])
        _replace(self.csv_path, buffer.getvalue().encode("utf-8"))

    def _write_parquet(self) -> None:
        import pyarrow as pa
        import pyarrow.parquet as pq

        arrow = {"float": pa.float64(), "int": pa.int64(), "bool": pa.bool_(), "str": pa.string()}
        schema = pa.schema([(c, arrow[column_type(c)]) for c in self.columns])
        table = pa.Table.from_pylist([{c: _cell(row.get(c), column_type(c)) for c in self.columns} for row in self.rows], schema=schema)
        temporary = self.parquet_path.with_suffix(".parquet.tmp")
        pq.write_table(table, temporary)
        os.replace(temporary, self.parquet_path)


def _cell(value: object, kind: str) -> object:
    if value is None:
        return None
    if kind == "float":
        return float(value)  # type: ignore[arg-type]
    if kind == "int":
        return int(value)  # type: ignore[call-overload]
    return value if kind != "str" else str(value)


def _replace(path: Path, data: bytes) -> None:
    temporary = path.with_name(path.name + ".tmp")
    with temporary.open("wb") as stream:
        stream.write(data)
        stream.flush()
        os.fsync(stream.fileno())
    os.replace(temporary, path)


def read_rows(folder: Path) -> list[dict[str, Any]]:
    """The rows of ``folder``'s ``results.csv``, typed; a last line cut by a kill is dropped."""
    path = folder / CSV_NAME
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise UavmError(f"{path}: cannot read the results: {exc.strerror or exc}") from None
    if text and not text.endswith("\n"):
        text = text[: text.rfind("\n") + 1]  # the kill cut the last row: that case is not done
    lines = list(csv.reader(io.StringIO(text)))
    if not lines:
        return []
    header = lines[0]
    kinds = [column_type(c) for c in header]
    rows = []
    for n, line in enumerate(lines[1:], start=2):
        if len(line) != len(header):
            raise UavmError(f"{path}:{n}: {len(line)} values, the header names {len(header)}")
        rows.append({c: _value(v, k) for c, v, k in zip(header, line, kinds, strict=True)})
    return rows


def is_number(value: object) -> bool:
    """A finite float or int (not a bool): a value a figure can place."""
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
