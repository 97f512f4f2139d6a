"""Write a generated table into README.md between two HTML comment markers (shared by the table scripts).

    from readme_section import replace_section
    replace_section(Path("README.md"), "<!-- arms-table:start -->", "<!-- arms-table:end -->", table)

Import it from any script in this folder (``sys.path[0]`` is the script's directory).
"""

from __future__ import annotations

import os
import re
from pathlib import Path


def replace_section(path: Path, start: str, end: str, body: str) -> None:
    """Replace what lies between ``start`` and ``end`` in ``path`` with ``body``, atomically."""
    text = path.read_text()
    pattern = re.compile(re.escape(start) + r".*?" + re.escape(end), re.S)
    if not pattern.search(text):
        raise SystemExit(f"{path}: markers {start} ... {end} not found; add them where the table goes")
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(pattern.sub(lambda _: f"{start}\n{body}\n{end}", text, count=1))
    os.replace(tmp, path)
