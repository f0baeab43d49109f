"""The table of a sweep: one row per point, in ``points.parquet`` (pyarrow) and ``points.csv``.

Rows arrive as points finish, in any order. Each is appended at once to ``points.jsonl`` (one JSON object a
line, flushed: a killed process loses nothing), and the whole table is rewritten — to a temporary name, then
renamed — every :data:`FLUSH_EVERY` rows or :data:`FLUSH_SECONDS`, and at the end: a reader opening
``points.parquet`` (once: ``pq.read_table(open(path, "rb"))``) sees a complete table, never a half-written one.
:func:`load_rows` reads the table back for ``--resume`` from both files (a torn last line of the journal, a
write cut by a full disk, is skipped). A write that fails raises :class:`TableWriteError` naming the file;
what was written before stays readable.

Columns: ``point`` (the point's id), one column per swept key, then the metric columns of
:mod:`rlc.experiments.point`; the unit of each metric is in the parquet field's metadata (``unit``).
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import time
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from rlc.atomic import atomic_path
from rlc.errors import RLCError
from rlc.experiments.point import METRIC_COLUMNS

FLUSH_EVERY = 50
FLUSH_SECONDS = 2.0
JOURNAL, PARQUET, CSV = "points.jsonl", "points.parquet", "points.csv"
INTEGER_COLUMNS = ("iterations", "best_iteration", "first_below_epsilon", "diverged_iteration")
TEXT_COLUMNS = ("point", "status", "message", "worker")


class TableWriteError(RLCError):
    """A file of the table could not be written (full disk, permissions); ``str(error)`` names it."""


def _type_of(values: Iterable[Any]):
    """The arrow type of a swept key's column from its values."""
    import pyarrow as pa

    seen = [v for v in values if v is not None]
    if seen and all(isinstance(v, bool) for v in seen):
        return pa.bool_()
    if seen and all(isinstance(v, int) and not isinstance(v, bool) for v in seen):
        return pa.int64()
    if seen and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in seen):
        return pa.float64()
    return pa.string()


def load_rows(folder: Path) -> dict[str, dict[str, Any]]:
    """The rows saved in ``folder`` (point id → row): the parquet table, then the journal's rows."""
    rows: dict[str, dict[str, Any]] = {}
    parquet = folder / PARQUET
    if parquet.exists():
        import pyarrow.parquet as pq

        with open(parquet, "rb") as stream:
            for row in pq.read_table(stream).to_pylist():
                rows[row["point"]] = row
    journal = folder / JOURNAL
    if journal.exists():
        for line in journal.read_text(encoding="utf-8", errors="replace").splitlines():
            try:
                row = json.loads(line)
            except json.JSONDecodeError:
                continue  # a line torn by a kill or a full disk
            if isinstance(row, dict) and "point" in row:
                rows.setdefault(row["point"], row)
    return rows


class PointTable:
    """The rows of a sweep kept in memory and on disk (see the module docstring).

    Parameters
    ----------
    folder : Path
        Where ``points.jsonl``, ``points.parquet`` and ``points.csv`` live.
    keys : sequence of str
        The swept keys (columns after ``point``).
    order : sequence of str
        Point ids in the sweep's order (the files' row order; rows of other points follow).
    units : dict of str to str
        Unit per metric column, stored in the parquet schema.
    rows : dict, optional
        Rows already saved (:func:`load_rows`).
    """

    def __init__(self, folder: Path, *, keys: Sequence[str], order: Sequence[str], units: dict[str, str],
                 rows: dict[str, dict[str, Any]] | None = None) -> None:
        self.folder = folder
        self.columns = ("point", *keys, *METRIC_COLUMNS)
        self.keys = tuple(keys)
        self.order = {point: k for k, point in enumerate(order)}
        self.units = units
        self.rows: dict[str, dict[str, Any]] = dict(rows or {})
        self._unsaved = 0
        self._saved_at = time.monotonic()
        self._journal = None

    def __contains__(self, point: str) -> bool:
        return point in self.rows

    def add(self, row: dict[str, Any]) -> None:
        """Record a finished point: journal it now; rewrite the table when due."""
        row = {column: row.get(column) for column in self.columns}
        self.rows[row["point"]] = row
        path = self.folder / JOURNAL
        try:
            if self._journal is None:
                self._journal = self._open_journal(path)
            self._journal.write(json.dumps(row, separators=(",", ":")) + "\n")
            self._journal.flush()
        except OSError as error:
            raise TableWriteError(f"cannot write {path}: {error.strerror or error}") from None
        self._unsaved += 1
        if self._unsaved >= FLUSH_EVERY or time.monotonic() - self._saved_at >= FLUSH_SECONDS:
            self.save()

    @staticmethod
    def _open_journal(path: Path):
        """The journal opened for appending, on a fresh line (after a torn one)."""
        path.parent.mkdir(parents=True, exist_ok=True)
        stream = open(path, "a+", encoding="utf-8")
        if stream.tell() > 0:
            stream.seek(stream.tell() - 1)
            last = stream.read(1)
            if last != "\n":
                stream.write("\n")
        return stream

    def ordered(self) -> list[dict[str, Any]]:
        """The rows in the sweep's order."""
        far = len(self.order)
        return sorted(self.rows.values(), key=lambda row: (self.order.get(row["point"], far), row["point"]))

    def save(self) -> None:
        """Rewrite ``points.parquet`` and ``points.csv`` atomically (each under a temporary name, renamed)."""
        rows = self.ordered()
        for name, write in ((PARQUET, self._write_parquet), (CSV, self._write_csv)):
            path = self.folder / name
            try:
                with atomic_path(path) as temporary:
                    write(temporary, rows)
            except OSError as error:
                raise TableWriteError(f"cannot write {path}: {error.strerror or error}") from None
        self._unsaved = 0
        self._saved_at = time.monotonic()

    def close(self) -> None:
        """Flush the journal to the disk and close it (the table itself is written by :meth:`save`)."""
        if self._journal is not None:
            try:
                os.fsync(self._journal.fileno())
                self._journal.close()
            except OSError:
                pass
            self._journal = None

    def schema(self):
        """The arrow schema: text, integer and float columns; each metric's unit in its field's metadata."""
        import pyarrow as pa

        fields = []
        for column in self.columns:
            if column in TEXT_COLUMNS:
                kind = pa.string()
            elif column in INTEGER_COLUMNS:
                kind = pa.int64()
            elif column in self.keys:
                kind = _type_of(row.get(column) for row in self.rows.values())
            else:
                kind = pa.float64()
            unit = self.units.get(column)
            fields.append(pa.field(column, kind, metadata={"unit": unit} if unit else None))
        return pa.schema(fields)

    def _write_parquet(self, path: Path, rows: list[dict[str, Any]]) -> None:
        import pyarrow as pa
        import pyarrow.parquet as pq

        schema = self.schema()
        columns = {column: [_cast(row.get(column), schema.field(column).type) for row in rows]
                   for column in self.columns}
        pq.write_table(pa.table(columns, schema=schema), path)

    def _write_csv(self, path: Path, rows: list[dict[str, Any]]) -> None:
        buffer = io.StringIO()
        writer = csv.writer(buffer, lineterminator="\n")
        writer.writerow(self.columns)
        for row in rows:
            writer.writerow([_text(row.get(column)) for column in self.columns])
        with open(path, "w", encoding="utf-8", newline="") as stream:
            stream.write(buffer.getvalue())


def _cast(value: Any, kind) -> Any:
    import pyarrow as pa

    if value is None:
        return None
    if pa.types.is_string(kind):
        return str(value)
    if pa.types.is_floating(kind):
        return float(value)
    return value


def _text(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return "nan" if math.isnan(value) else repr(value)
    if isinstance(value, bool):
        return "true" if value else "false"
    return str(value)


def read_table(folder: str | Path) -> list[dict[str, Any]]:
    """``points.parquet`` of a sweep folder as rows (opened once, so a concurrent rewrite cannot mix two)."""
    import pyarrow.parquet as pq

    with open(Path(folder) / PARQUET, "rb") as stream:
        return pq.read_table(stream).to_pylist()

