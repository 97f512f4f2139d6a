"""Running a study on Dask: one task per cell, records written as cells finish, resumable.

- The tasks go to a Dask ``distributed`` cluster: an embedded
  :class:`distributed.LocalCluster` (one single-threaded worker process per
  core by default, or ``workers``), an existing scheduler at ``scheduler``
  (e.g. ``tcp://HOST:8786``), or a :class:`distributed.Client` the caller
  made. Nothing else changes between the three, so a study scales by pointing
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
"""

from __future__ import annotations

import asyncio
import logging
import os
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterator

from .. import progress
from ..exceptions import InvalidInputError
from ..fileio import atomic_path, ensure_dir
from .cell import CellResult, one_line, reference_set, run_cell, versions
from .records import RecordStore
from .spec import Cell, Study

__all__ = ["run_study", "StudyRun", "local_cluster", "connect"]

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


def local_cluster(workers: int | None = None, threads: int = 1) -> Any:
    """A ``distributed.LocalCluster`` of ``workers`` single-threaded worker processes (default: one per core).

    Each worker runs one cell at a time, and the cell's batched dynamics use
    ``threads`` threads (``SYNERGY_PIN_THREADS`` in the workers).
    """
    import dask
    from distributed import LocalCluster

    n = workers if workers is not None else max(1, os.cpu_count() or 1)
    if n < 1:
        raise InvalidInputError(f"--workers must be ≥ 1, got {n}")
    # The scheduler's HTTP server (dashboard, health checks) on a free loopback port: not 8787, which
    # another cluster on the machine may hold (with None it still binds 8787, warning when taken), and
    # not ":0", which listens on every interface. The scheduler and workers bind to loopback already.
    # Dask's nanny starts workers with MALLOC_TRIM_THRESHOLD_=65536, so that freed memory goes back to
    # the OS at once; setting it also turns off glibc's dynamic mmap threshold, and every large numpy
    # temporary of a cell is then mapped and unmapped afresh: a cell ran 13 % slower in such a worker
    # than in-process, 2 % without it. Our cells' peak memory is estimated and capped before they run
    # (synergy_pin.validation), so the local cluster's workers keep glibc's defaults. The nannies read the
    # setting when they are made, so it also holds when one restarts a worker.
    with dask.config.set({"distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None}):
        return LocalCluster(
            n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address="127.0.0.1:0",
            silence_logs=logging.ERROR,
            env={"SYNERGY_PIN_THREADS": str(threads), "SYNERGY_PIN_BLAS_THREADS": "1"},
        )


def connect(scheduler: str, timeout: float = 10.0) -> Any:
    """A client of the Dask scheduler at ``scheduler`` (``tcp://HOST:8786``); a clear error if unreachable."""
    from distributed import Client

    try:
        return Client(scheduler, timeout=timeout)
    except (OSError, TimeoutError, ValueError) as exc:
        raise InvalidInputError(
            f"cannot reach the Dask scheduler at '{scheduler}' ({one_line(exc)}); start one with "
            "'dask scheduler' and 'dask worker ADDRESS', or leave out --scheduler to use a local cluster"
        ) from None


@contextmanager
def _client(workers: int | None, scheduler: str | None, threads: int) -> Iterator[Any]:
    from distributed import Client

    if scheduler:
        with connect(scheduler) as client:
            yield client
        return
    with local_cluster(workers, threads) as cluster, Client(cluster) as client:
        yield client


def _failed(cell: Cell, exc: BaseException) -> dict[str, Any]:
    """The record of a cell whose task did not return (its worker died too often, or it was cancelled)."""
    return {
        "cell_id": cell.id, "study": cell.study, "label": cell.describe(), "params": cell.params(),
        "status": "failed", "error": one_line(exc), "robot": None, "versions": versions(),
        "result": None, "adaptation": None,
        "run": {"worker": None, "host": None, "pid": None, "finished": None, "seconds": {}, "set_file": None},
    }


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
    ``on_record`` is called with each record as it is written.
    """
    folder = ensure_dir(out)
    store = RecordStore(folder)
    with store.open(drop_failed=retry_failed):
        with atomic_path(folder / SPEC_COPY) as tmp:
            tmp.write_text(study.source)
        done = store.read()
        todo = [c for c in study.cells if c.id not in done]
        if todo:
            if client is not None:
                _run(client, todo, store, folder, keep_sets, on_record, study.name)
            else:
                threads = max(c.threads for c in todo)
                with _client(workers, scheduler, threads) as cl:
                    _run(cl, todo, store, folder, keep_sets, on_record, study.name)
        final = store.read()
    records = [final[c.id] for c in study.cells if c.id in final]
    failed = sum(1 for r in records if r.get("status") != "ok")
    return StudyRun(folder, len(study.cells), len(todo), len(study.cells) - len(todo), failed, records)


def _run(client: Any, todo: list[Cell], store: RecordStore, folder: Path, keep_sets: bool,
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
    refs.clear()  # the scheduler keeps each reference until its dependents have run
    bar = progress.bar(len(futures), f"study {name}")
    n_failed = 0
    try:
        for fut in as_completed(list(futures)):
            cell = futures.pop(fut)
            try:
                res: CellResult = fut.result()
                record = res.record
            except (Exception, asyncio.CancelledError) as exc:  # KilledWorker, a lost dependency, ...
                record = _failed(cell, exc)
                res = CellResult(record)
            if res.set_bytes is not None:
                sets = ensure_dir(folder / "sets")
                with atomic_path(sets / f"{cell.id}.npz", suffix=".npz") as tmp:
                    tmp.write_bytes(res.set_bytes)
                record["run"]["set_file"] = f"sets/{cell.id}.npz"
            store.append(record)
            fut.release()
            n_failed += record["status"] != "ok"
            bar.update(1)
            if n_failed:
                bar.set_postfix_str(f"{n_failed} failed")
            if on_record is not None:
                on_record(record)
    finally:
        bar.close()
