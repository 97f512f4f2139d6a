"""Process-level faults (marked ``slow``; the default test run includes them): a kill -9 in the middle
of a save, and a full disk (a small tmpfs, mounted where the tests run as root)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path
from typing import Iterator

import numpy as np
import pytest

import synergy_pin as sp
from hostile import IS_ROOT
from synergy_pin.fileio import STALE_TEMP_SECONDS
from synergy_pin.synergies import SynergySet
from synergy_pin.synthesis import reduce

pytestmark = pytest.mark.slow

EARLIER = b"the earlier result, which must survive\n"


@pytest.fixture(scope="module")
def saved_set(random_set: SynergySet, tmp_path_factory: pytest.TempPathFactory) -> Path:
    syn = reduce(random_set, np.array([[0.3, 1.0], [1.2, 1.4], [0.9, 2.2], [0.1, 0.6]]))
    return sp.save(syn, Path(tmp_path_factory.mktemp("set")) / "set.npz")


# A child that runs 'synergy-pin adapt' with np.savez slowed down: it writes part of the file,
# says so, then waits to be killed.
_SLOW_SAVE = textwrap.dedent("""
    import sys, time
    import numpy as np
    from synergy_pin import cli

    def stalled(fh, **arrays):
        fh.write(b"PK\\x03\\x04 half of a synergy file")
        fh.flush()
        print("writing", flush=True)
        time.sleep(120)

    np.savez = stalled
    sys.exit(cli.main(sys.argv[1:]))
""")


def _kill_mid_save(saved_set: Path, out: Path) -> None:
    env = dict(os.environ, SYNERGY_PIN_THREADS="1")
    child = subprocess.Popen([sys.executable, "-c", _SLOW_SAVE, "adapt", "--quiet", "--synergies", str(saved_set),
                              "--robot", "planar_arm_2dof", "--out", str(out)],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    assert child.stdout is not None
    line = child.stdout.readline()
    assert line.strip() == "writing", (line, child.stderr.read() if child.stderr else "")
    child.send_signal(signal.SIGKILL)
    child.wait(timeout=30)
    assert child.returncode == -signal.SIGKILL


def _temps(folder: Path, name: str) -> list[Path]:
    return sorted(p for p in folder.iterdir() if p.name.startswith(f".{name}.") and p.name.endswith(".tmp"))


def test_kill_9_during_a_save_leaves_the_earlier_file_and_the_next_save_cleans_up(
    saved_set: Path, tmp_path: Path
) -> None:
    out = tmp_path / "adapted.npz"
    out.write_bytes(EARLIER)
    _kill_mid_save(saved_set, out)
    assert out.read_bytes() == EARLIER  # atomic: the half-written data never reached the target
    (left,) = _temps(tmp_path, out.name)  # SIGKILL runs no clean-up: the temporary stays ...
    assert left.read_bytes().startswith(b"PK")

    # ... until a later save of the same output, once it is stale (a fresh one may be a save under way).
    sp.save(sp.load(saved_set), out)
    assert _temps(tmp_path, out.name) == [left]
    old = time.time() - STALE_TEMP_SECONDS - 1
    os.utime(left, (old, old))
    sp.save(sp.load(saved_set), out)
    assert _temps(tmp_path, out.name) == []
    assert sp.load(out).n_synergies == 4


def test_kill_9_during_a_first_save_leaves_no_output(saved_set: Path, tmp_path: Path) -> None:
    out = tmp_path / "adapted.npz"
    _kill_mid_save(saved_set, out)
    assert not out.exists()


@pytest.fixture
def full_disk(tmp_path: Path) -> Iterator[Path]:
    """A 256 KiB tmpfs, nearly full, mounted for the test."""
    if not IS_ROOT:
        pytest.skip("mounting a small tmpfs to fill it needs root")
    mnt = tmp_path / "disk"
    mnt.mkdir()
    proc = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=256k", "tmpfs", str(mnt)], capture_output=True, text=True)
    if proc.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here ({proc.stderr.strip() or proc.returncode})")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], check=False)


def _fill(folder: Path, leave: int) -> None:
    st = os.statvfs(folder)
    free = st.f_bavail * st.f_frsize
    with open(folder / "filler", "wb") as fh:
        fh.write(b"\0" * max(free - leave, 0))


def test_a_full_disk_is_one_line_and_exit_2_with_the_earlier_file_intact(saved_set: Path, full_disk: Path) -> None:
    out = full_disk / "adapted.npz"
    out.write_bytes(EARLIER)
    _fill(full_disk, leave=16 * 1024)  # a synergy set needs more than that
    before = sorted(p.name for p in full_disk.iterdir())
    env = dict(os.environ, SYNERGY_PIN_THREADS="1")
    proc = subprocess.run([sys.executable, "-m", "synergy_pin", "adapt", "--quiet", "--synergies", str(saved_set),
                           "--robot", "planar_arm_2dof", "--out", str(out)], capture_output=True, text=True, env=env,
                          timeout=120)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("synergy-pin: error: cannot write"), proc.stderr
    assert "No space left on device" in lines[0] and "unchanged" in lines[0], lines[0]
    assert "Traceback" not in proc.stderr
    assert out.read_bytes() == EARLIER
    assert sorted(p.name for p in full_disk.iterdir()) == before  # no temporary left behind


def test_a_full_disk_through_the_api_is_an_output_error(saved_set: Path, full_disk: Path) -> None:
    _fill(full_disk, leave=8 * 1024)
    with pytest.raises(sp.OutputError, match="No space left on device") as err:
        sp.save(sp.load(saved_set), full_disk / "set.npz")
    assert isinstance(err.value, OSError) and err.value.errno == 28
    assert sorted(p.name for p in full_disk.iterdir()) == ["filler"]
