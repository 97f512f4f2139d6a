"""Progress reporting for long loops (stderr, only on a terminal unless forced)."""

from __future__ import annotations

import sys
from typing import Any, Iterable, Iterator, TypeVar

T = TypeVar("T")

# Set by the CLI: None = auto (bars on a TTY), True = never, False = always.
DISABLE: bool | None = None


def progress(it: Iterable[T], desc: str, total: int | None = None) -> Iterator[T]:
    """Wrap ``it`` in a tqdm bar on stderr."""
    from tqdm.auto import tqdm

    yield from tqdm(it, desc=desc, total=total, disable=DISABLE, file=sys.stderr, leave=False, dynamic_ncols=True)


def status(msg: str) -> None:
    """One-line status on stderr (suppressed when progress is disabled)."""
    if DISABLE is not True:
        print(msg, file=sys.stderr, flush=True)


def bar(total: int, desc: str) -> Any:
    """A manually driven tqdm bar on stderr (``.n``, ``.set_postfix_str``, ``.close``)."""
    from tqdm.auto import tqdm

    return tqdm(total=total, desc=desc, disable=DISABLE, file=sys.stderr, leave=False, dynamic_ncols=True)
