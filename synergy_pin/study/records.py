"""The study's table of results: one JSON line per finished cell, in ``DIR/records.jsonl``.

Each record is appended by a single ``write`` of one complete line and
flushed to disk before the next cell is taken, so a run that is killed loses
at most the line being written. Reading drops such a torn last line (one
without its newline), and :meth:`RecordStore.open` cuts it off before new
lines are appended. Only the process that runs the study (the Dask client)
writes, and it holds ``DIR/.lock`` while it does, so two runs cannot
interleave.

A record (see :func:`synergy_pin.study.cell.run_cell`) holds ``cell_id``,
``study``, ``params``, ``status`` (``"ok"`` or ``"failed"``), ``error`` (one
line or ``None``), ``robot``, ``versions``, ``result``, ``adaptation`` and
``run``. ``run`` is how this record was produced (worker, timings, set file);
it is the only part that may differ between two runs of the same cell, and
:func:`comparable` leaves it out.
"""

from __future__ import annotations

import json
import os
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator

from ..exceptions import InvalidInputError
from ..fileio import atomic_path, ensure_dir, to_jsonable

__all__ = ["RecordStore", "comparable", "RECORDS", "NONDETERMINISTIC"]

RECORDS = "records.jsonl"
#: Record keys whose values depend on the run (worker, timings), not on the cell.
NONDETERMINISTIC = ("run",)


def comparable(record: dict[str, Any]) -> dict[str, Any]:
    """``record`` without the parts that depend on the run (see :data:`NONDETERMINISTIC`)."""
    return {k: v for k, v in record.items() if k not in NONDETERMINISTIC}


class RecordStore:
    """Records of one study folder, keyed by cell id."""

    def __init__(self, folder: str | os.PathLike[str]) -> None:
        self.folder = Path(folder)
        self.path = self.folder / RECORDS

    # ----------------------------------------------------------------- reading
    def _lines(self) -> tuple[list[dict[str, Any]], int]:
        """Complete records and the byte length of the complete part of the file."""
        try:
            data = self.path.read_bytes()
        except FileNotFoundError:
            return [], 0
        end = data.rfind(b"\n") + 1  # a last line without "\n" is torn: the writer was killed
        out: list[dict[str, Any]] = []
        for n, line in enumerate(data[:end].splitlines(), 1):
            if not line.strip():
                continue
            try:
                rec = json.loads(line)
            except json.JSONDecodeError:
                raise InvalidInputError(
                    f"{self.path} line {n} is not a JSON record; remove that line to resume the study"
                ) from None
            if not isinstance(rec, dict) or "cell_id" not in rec:
                raise InvalidInputError(f"{self.path} line {n} is not a study record (no cell_id)")
            out.append(rec)
        return out, end

    def read(self) -> dict[str, dict[str, Any]]:
        """cell id -> record (the first record of a cell wins; later copies are ignored)."""
        out: dict[str, dict[str, Any]] = {}
        for rec in self._lines()[0]:
            out.setdefault(rec["cell_id"], rec)
        return out

    # ----------------------------------------------------------------- writing
    @contextmanager
    def open(self, *, drop_failed: bool = False) -> Iterator["RecordStore"]:
        """Hold the folder's lock, repair a torn last line; with ``drop_failed``, forget failed cells."""
        ensure_dir(self.folder)
        with _lock(self.folder / ".lock"):
            records, end = self._lines()
            size = self.path.stat().st_size if self.path.exists() else 0
            if drop_failed and any(r.get("status") != "ok" for r in records):
                self._rewrite([r for r in records if r.get("status") == "ok"])
            elif end < size:
                os.truncate(self.path, end)
            yield self

    def append(self, record: dict[str, Any]) -> None:
        """Append one record as one line, durably."""
        line = (json.dumps(to_jsonable(record), sort_keys=True, allow_nan=False) + "\n").encode()
        fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o666)
        try:
            view = memoryview(line)
            while view:
                view = view[os.write(fd, view):]
            os.fsync(fd)
        finally:
            os.close(fd)

    def _rewrite(self, records: list[dict[str, Any]]) -> None:
        with atomic_path(self.path) as tmp:
            tmp.write_text("".join(json.dumps(r, sort_keys=True) + "\n" for r in records))


@contextmanager
def _lock(path: Path) -> Iterator[None]:
    """An exclusive advisory lock on ``path`` (released by the kernel if the process dies)."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - no flock on this platform: run unlocked
        yield
        return
    fh = open(path, "a")
    try:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise InvalidInputError(
                f"another study run is writing to '{path.parent}' (it holds {path.name}); "
                "wait for it to finish or use another --out folder"
            ) from None
        yield
    finally:
        fh.close()
