"""Running a study on Dask: one task per cell, records written as cells finish, resumable.

- The tasks go to a Dask ``distributed`` cluster: an embedded
  :class:`distributed.LocalCluster` (one single-threaded worker process per
  core by default, or ``workers``), an existing scheduler at ``scheduler``
  (e.g. ``tcp://HOST:8786``), or a :class:`distributed.Client` the caller
  made (:mod:`.cluster`). Nothing else changes between the three, so a study scales by pointing
  it at a bigger cluster.
- Cells whose record is already in ``DIR/records.jsonl`` are skipped, so a
  rerun after a crash or a kill redoes only the cells that were in flight.
- The client is the only writer: each finished cell is appended at once (and,
  with ``keep_sets``, its set saved to ``DIR/sets/<cell_id>.npz`` first). A
  cell that raised is a failed record; a cell whose worker died is retried by
  Dask (``distributed.scheduler.allowed-failures``) and recorded as failed
  when the retries run out. Every submitted cell ends as exactly one record.
- Cells that compare adaptation depend on the nominal body's set: the nominal
  cell's task (or, if that cell is already recorded, a task that recomputes
  its set, deterministically) is passed to them as a Dask dependency.

Faults, each one line (:func:`check_study_args` runs the checks that need no
cluster before any work):

- ``--out`` must be a folder of its own: not empty, not the current folder,
  not a file. Nothing is written to it until the first cell's record is: a
  study that fails before (a scheduler that cannot be reached, a bad records
  file, a signal, a full disk at the first write) leaves it as it was found
  (no new folder, no replaced ``study.toml``, no ``.lock``).
- Scheduler addresses, and the probe of a scheduler before Dask connects to it: :mod:`.cluster`.
- SIGINT and SIGTERM (while the run owns its cluster or client) stop it
  through :class:`~synergy_pin.interrupts.Interrupted`: the cells in flight are
  cancelled, the local cluster is closed (its worker processes, born with
  SIGINT blocked, do not see a terminal's Ctrl-C), the records written so far
  stay complete.
- Warnings raised in a cell (in a worker) come back with its result and are
  issued once each in this process, as :class:`~synergy_pin.exceptions.SynergyPinWarning`.
"""

from __future__ import annotations

import asyncio
import logging
import os
import shutil
import warnings
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from .. import progress
from ..exceptions import InvalidInputError, OutputError, SynergyPinWarning
from ..fileio import as_path, atomic_path, ensure_dir
from ..interrupts import Interrupted, deferred, stop_on_signals
from .cell import CellResult, one_line, reference_set, run_cell, versions
from .records import LOCK, RECORDS, RecordStore, check_lock_file
from .cluster import (
    CONNECT_TIMEOUT,
    PROTOCOLS,
    check_scheduler_address,
    connect,
    local_cluster,
    open_client,
    probe_scheduler,
)
from .plan import Cell, Study

__all__ = ["run_study", "StudyRun", "local_cluster", "connect", "check_study_args", "check_study_out",
           "check_scheduler_address", "probe_scheduler", "PROTOCOLS", "CONNECT_TIMEOUT", "SPEC_COPY"]

#: The copy of the study file a run keeps in its folder.
SPEC_COPY = "study.toml"

@dataclass(frozen=True)
class StudyRun:
    """What a call of :func:`run_study` did.

    ``records``: one per cell of the study that has a record, in the study's
    cell order; ``ran``: cells computed now; ``skipped``: cells already
    recorded; ``failed``: records of the study with ``status != "ok"``.
    """

    folder: Path
    total: int
    ran: int
    skipped: int
    failed: int
    records: list[dict[str, Any]]

    @property
    def errors(self) -> list[str]:
        return [f"{r['label']}: {r['error']}" for r in self.records if r.get("status") != "ok"]


def check_study_out(out: Any) -> Path:
    """``out`` as a study's output folder, checked but not created: not empty, not the current folder,
    not a file or another non-folder, and its records and lock file usable. Raises :class:`InvalidInputError`."""
    if isinstance(out, str) and not out.strip():
        raise InvalidInputError("--out is empty; give the study a folder of its own, e.g. --out results/NAME "
                                "(it writes records.jsonl, study.toml and .lock there)")
    folder = as_path(out, "study's output folder (--out)")
    try:
        here = Path.cwd().resolve()
    except OSError:
        here = None
    if here is not None and folder.resolve() == here:
        raise InvalidInputError(f"--out '{out}' is the current folder; give the study a folder of its own, e.g. "
                                "--out results/NAME (it writes records.jsonl, study.toml and .lock there)")
    if os.path.lexists(folder) and not folder.is_dir():
        kind = "a file" if folder.is_file() else "not a folder"
        raise OutputError(f"cannot use '{folder}' as the study's output folder: it is {kind}; give a folder")
    for parent in folder.resolve().parents:
        if os.path.lexists(parent) and not parent.is_dir():
            raise OutputError(f"cannot create the study's output folder '{folder}': '{parent}' is not a folder")
        if parent.is_dir():
            break
    check_lock_file(folder / LOCK)
    return folder


def check_study_args(out: Any, *, scheduler: str | None = None, workers: int | None = None) -> Path:
    """Every check of a study run that needs no cluster and no work, for the command line to call first.

    ``out`` (:func:`check_study_out`), ``scheduler`` (:func:`check_scheduler_address`; not contacted),
    ``workers`` (an integer >= 1, not with ``scheduler``), and the records already in ``out``
    (read and checked line by line). Returns the output folder.
    """
    from ..validation import count

    if workers is not None:
        count("--workers", workers, 1, 4096)
    if workers is not None and scheduler:
        raise InvalidInputError("give --workers (a local cluster) or --scheduler (an existing one), not both")
    if scheduler is not None:
        check_scheduler_address(scheduler)
    folder = check_study_out(out)
    RecordStore(folder).read()
    return folder



def _failed(cell: Cell, exc: BaseException) -> dict[str, Any]:
    """The record of a cell whose task did not return (its worker died too often, or it was cancelled)."""
    return {
        "cell_id": cell.id, "study": cell.study, "label": cell.describe(), "params": cell.params(),
        "status": "failed", "error": one_line(exc), "robot": None, "versions": versions(),
        "result": None, "adaptation": None,
        "run": {"worker": None, "host": None, "pid": None, "finished": None, "seconds": {}, "set_file": None},
    }


class _Output:
    """The study's output folder, made at the first record: until then ``--out`` is left as it was found.

    :meth:`start` (before the first record) creates the folder, takes the lock,
    writes ``study.toml`` and repairs the records file; :meth:`rollback` undoes
    what :meth:`start` and a failed first record did, so a study that fails
    before its first record leaves the folder as it was.
    """

    def __init__(self, folder: Path, store: RecordStore, source: str, drop_failed: bool, stack: ExitStack) -> None:
        self.folder, self.store, self.source, self.drop_failed, self.stack = folder, store, source, drop_failed, stack
        self.started = False
        self.recorded = 0
        self._made_dirs: list[Path] = []
        self._made_files: list[Path] = []
        self._spec_before: bytes | None = None
        self._locked = False

    def lock_if_present(self) -> None:
        """Take the lock now when the folder already has one (taking it then changes nothing)."""
        if (self.folder / LOCK).is_file():
            self.stack.enter_context(self.store.lock())
            self._locked = True

    def start(self) -> None:
        missing = []
        for d in (self.folder, *self.folder.parents):
            if os.path.lexists(d):
                break
            missing.append(d)
        ensure_dir(self.folder)
        self._made_dirs = missing  # deepest first
        for name in (LOCK, RECORDS):
            if not os.path.lexists(self.folder / name):
                self._made_files.append(self.folder / name)
        if not self._locked:
            self.stack.enter_context(self.store.lock())
            self._locked = True
        spec = self.folder / SPEC_COPY
        if spec.is_file():
            self._spec_before = spec.read_bytes()
        else:
            self._made_files.append(spec)
        with atomic_path(spec) as tmp:
            tmp.write_text(self.source)
        self.store.prepare(drop_failed=self.drop_failed)
        self.started = True

    def save_set(self, cell_id: str, data: bytes) -> str:
        sets = self.folder / "sets"
        if not sets.is_dir():
            self._made_dirs.insert(0, sets)
        ensure_dir(sets)
        target = sets / f"{cell_id}.npz"
        if not target.exists():
            self._made_files.append(target)
        with atomic_path(target, suffix=".npz") as tmp:
            tmp.write_bytes(data)
        return f"sets/{cell_id}.npz"

    def append(self, record: dict[str, Any]) -> None:
        with deferred():
            if self.recorded:
                self.store.append(record)
            else:
                try:
                    if not self.started:
                        self.start()
                    self.store.append(record)
                except BaseException:
                    self.rollback()
                    raise
            self.recorded += 1

    def rollback(self) -> None:
        """Undo :meth:`start` if no record was written since (a no-op otherwise)."""
        if self.recorded:
            return
        with deferred():
            if self._spec_before is not None:
                try:
                    (self.folder / SPEC_COPY).write_bytes(self._spec_before)
                except OSError:
                    pass
            for f in self._made_files:
                if f.name == RECORDS and f.is_file() and f.stat().st_size > 0:
                    continue  # records another run wrote meanwhile
                try:
                    f.unlink()
                except OSError:
                    pass
            for d in self._made_dirs:
                shutil.rmtree(d, ignore_errors=True) if d.name == "sets" else _rmdir(d)
            self.started = False


def _rmdir(d: Path) -> None:
    try:
        d.rmdir()
    except OSError:
        pass


def run_study(
    study: Study,
    out: str | os.PathLike[str],
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    client: Any = None,
    keep_sets: bool = False,
    retry_failed: bool = False,
    on_record: Callable[[dict[str, Any]], None] | None = None,
) -> StudyRun:
    """Run every cell of ``study`` not yet recorded in the folder ``out``; see the module docstring.

    ``retry_failed`` forgets failed records first, so their cells run again.
    ``on_record`` is called with each record as it is written. Without ``client``
    (the run owns its cluster or its connection), SIGINT and SIGTERM raise
    :class:`~synergy_pin.interrupts.Interrupted` once the cells in flight are cancelled,
    the cluster is closed and the records are complete; its message says what was kept.
    """
    folder = check_study_args(out, scheduler=scheduler, workers=workers if client is None else None)
    store = RecordStore(folder)
    with ExitStack() as stack:
        output = _Output(folder, store, study.source, retry_failed, stack)
        output.lock_if_present()
        recorded = store.read()
        done = {cid: r for cid, r in recorded.items() if not (retry_failed and r.get("status") != "ok")}
        todo = [c for c in study.cells if c.id not in done]
        if todo:
            if client is not None:
                _run(client, todo, output, keep_sets, on_record, study.name)
            else:
                try:
                    with stop_on_signals():
                        threads = max(c.threads for c in todo)
                        with open_client(workers, scheduler, threads) as cl:
                            _run(cl, todo, output, keep_sets, on_record, study.name)
                except Interrupted as exc:
                    raise exc.with_message(_kept(exc, output, len(study.cells))) from None
        final = store.read() if output.recorded or not todo else recorded
    records = [final[c.id] for c in study.cells if c.id in final]
    failed = sum(1 for r in records if r.get("status") != "ok")
    return StudyRun(folder, len(study.cells), len(todo), len(study.cells) - len(todo), failed, records)


def _kept(exc: Interrupted, output: _Output, total: int) -> str:
    """What an interrupted run kept, for its one line."""
    if not output.recorded:
        return (f"interrupted by {exc.name} before the first cell was recorded; '{output.folder}' is as it was. "
                "Rerun the same command to start again")
    return (f"interrupted by {exc.name}: {output.recorded} cell{'s' if output.recorded != 1 else ''} recorded now "
            f"in '{output.folder / RECORDS}' ({total} in the study); rerun the same command to resume")


def _run(client: Any, todo: list[Cell], output: _Output, keep_sets: bool,
         on_record: Callable[[dict[str, Any]], None] | None, name: str) -> None:
    from distributed import as_completed

    # The nominal cells that others adapt go first; each hands its set to its varied bodies.
    refs: dict[str, Any] = {}
    futures: dict[Any, Cell] = {}
    needed = {c.reference().id for c in todo if c.compare_adaptation and not c.body.is_nominal}
    for cell in sorted(todo, key=lambda c: not c.body.is_nominal):
        if cell.body.is_nominal:
            fut = client.submit(run_cell, cell, keep_set=keep_sets, provide_reference=cell.id in needed,
                                key=f"cell-{cell.id}", pure=False)
            refs[cell.id] = fut
        else:
            ref = None
            if cell.compare_adaptation:
                rid = cell.reference().id
                if rid not in refs:
                    refs[rid] = client.submit(reference_set, cell.reference(), key=f"reference-{rid}", pure=False)
                ref = refs[rid]
            fut = client.submit(run_cell, cell, ref, keep_set=keep_sets, key=f"cell-{cell.id}", pure=False)
        futures[fut] = cell
    pending = list(futures) + list(refs.values())
    refs.clear()  # the scheduler keeps each reference until its dependents have run
    bar = progress.bar(len(futures), f"study {name}")
    n_failed = 0
    warned: set[str] = set()
    try:
        for fut in as_completed(list(futures)):
            cell = futures.pop(fut)
            try:
                res: CellResult = fut.result()
                record = res.record
            except (Exception, asyncio.CancelledError) as exc:  # KilledWorker, a lost dependency, ...
                record = _failed(cell, exc)
                res = CellResult(record)
            for text in res.warnings:  # raised in the worker: issued here, once each
                if text not in warned:
                    warned.add(text)
                    warnings.warn(f"{text} (cell {cell.describe()})", SynergyPinWarning, stacklevel=2)
            if res.set_bytes is not None:
                record["run"]["set_file"] = output.save_set(cell.id, res.set_bytes)
            output.append(record)
            fut.release()
            n_failed += record["status"] != "ok"
            bar.update(1)
            if n_failed:
                bar.set_postfix_str(f"{n_failed} failed")
            if on_record is not None:
                on_record(record)
    except KeyboardInterrupt:
        with deferred():  # a second Ctrl-C must not cut the clean-up short
            # The run ends in one line: the scheduler's ERROR that a key was forgotten while being gathered
            # (the cells cancelled below) is this interrupt, seen from the inside, and no news to the user.
            for name in ("distributed", "distributed.scheduler", "distributed.client", "distributed.core"):
                logging.getLogger(name).setLevel(logging.CRITICAL)
            try:
                client.cancel(pending, force=True)
            except Exception:
                pass
        raise
    finally:
        bar.close()
