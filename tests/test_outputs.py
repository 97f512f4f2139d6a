"""Outputs: what a replaced file keeps, symbolic links, stale temporaries, write errors, input files."""

from __future__ import annotations

import errno
import os
import stat
import time
from pathlib import Path

import numpy as np
import pytest

import synergy_pin as sp
from hostile import IS_ROOT
from synergy_pin.fileio import STALE_TEMP_SECONDS, atomic_path, check_input_file, check_writable
from synergy_pin.synergies import SynergySet
from synergy_pin.synthesis import reduce


@pytest.fixture(scope="module")
def small_set(random_set: SynergySet) -> SynergySet:
    return reduce(random_set, np.array([[0.3, 1.0], [1.2, 1.4], [0.9, 2.2]]))


@pytest.mark.parametrize("mode", [0o600, 0o640, 0o664, 0o755])
def test_a_replaced_file_keeps_its_mode(small_set: SynergySet, tmp_path: Path, mode: int) -> None:
    target = tmp_path / "arm.npz"
    target.write_bytes(b"old")
    os.chmod(target, mode)
    sp.save(small_set, target)
    assert stat.S_IMODE(os.stat(target).st_mode) == mode
    assert sp.load(target).n_synergies == 3


def test_a_new_file_gets_the_usual_mode(small_set: SynergySet, tmp_path: Path) -> None:
    mask = os.umask(0o022)
    try:
        sp.save(small_set, tmp_path / "new.npz")
    finally:
        os.umask(mask)
    assert stat.S_IMODE(os.stat(tmp_path / "new.npz").st_mode) == 0o644


@pytest.mark.skipif(not IS_ROOT, reason="changing a file's owner needs root")
def test_a_replaced_file_keeps_its_owner(small_set: SynergySet, tmp_path: Path) -> None:
    target = tmp_path / "arm.npz"
    target.write_bytes(b"old")
    os.chown(target, 4321, 4322)
    sp.save(small_set, target)
    st = os.stat(target)
    assert (st.st_uid, st.st_gid) == (4321, 4322)


def test_a_symlink_is_kept_and_its_target_written(small_set: SynergySet, tmp_path: Path) -> None:
    real = tmp_path / "data" / "arm.npz"
    real.parent.mkdir()
    real.write_bytes(b"old")
    link = tmp_path / "link.npz"
    link.symlink_to(real)
    sp.save(small_set, link)
    assert link.is_symlink() and os.readlink(link) == str(real)
    assert sp.load(real).n_synergies == 3
    assert sorted(p.name for p in real.parent.iterdir()) == ["arm.npz"]  # the temporary went next to the target


def _our_temp(folder: Path, name: str, age: float) -> Path:
    """A temporary as atomic_path names them, as if left by a process killed ``age`` seconds ago."""
    p = folder / f".{name}.ab12cd_9.npz.tmp"
    p.write_bytes(b"half a file")
    then = time.time() - age
    os.utime(p, (then, then))
    return p


def test_stale_temporaries_of_ours_are_removed_fresh_and_foreign_ones_kept(small_set: SynergySet, tmp_path: Path) -> None:
    stale = _our_temp(tmp_path, "arm.npz", STALE_TEMP_SECONDS + 60)
    fresh = tmp_path / ".arm.npz.zz99yy_8.tmp"  # another save of the same file may be under way
    fresh.write_bytes(b"in progress")
    other_target = _our_temp(tmp_path, "other.npz", STALE_TEMP_SECONDS + 60)  # not this output's
    lookalike = tmp_path / ".arm.npz.notours.tmp"  # not our naming
    lookalike.write_bytes(b"keep")
    os.utime(lookalike, (0, 0))
    sp.save(small_set, tmp_path / "arm.npz")
    assert not stale.exists()
    assert fresh.exists() and other_target.exists() and lookalike.exists()


@pytest.mark.skipif(not IS_ROOT, reason="making a file owned by another user needs root")
def test_another_users_stale_temporary_is_kept(small_set: SynergySet, tmp_path: Path) -> None:
    theirs = _our_temp(tmp_path, "arm.npz", STALE_TEMP_SECONDS + 60)
    os.chown(theirs, 4321, 4321)
    sp.save(small_set, tmp_path / "arm.npz")
    assert theirs.exists()


@pytest.mark.parametrize("code", [errno.ENOSPC, errno.EDQUOT, errno.EIO])
def test_a_write_error_is_one_output_error_and_changes_nothing(
    small_set: SynergySet, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, code: int
) -> None:
    target = tmp_path / "arm.npz"
    target.write_bytes(b"the earlier result")

    def full(fh, **arrays):  # np.savez on a full disk
        fh.write(b"partial")
        raise OSError(code, os.strerror(code))

    monkeypatch.setattr(np, "savez", full)
    with pytest.raises(sp.OutputError, match="cannot write .*arm.npz.*unchanged") as err:
        sp.save(small_set, target)
    assert isinstance(err.value, OSError) and err.value.errno == code
    assert target.read_bytes() == b"the earlier result"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["arm.npz"]


def test_an_error_that_is_not_about_the_disk_passes_through(tmp_path: Path) -> None:
    with pytest.raises(ZeroDivisionError):
        with atomic_path(tmp_path / "x.json") as tmp:
            tmp.write_text("{}")
            1 / 0
    assert list(tmp_path.iterdir()) == []


def test_outputs_that_are_inputs_are_refused(tmp_path: Path) -> None:
    src = tmp_path / "in.npz"
    src.write_bytes(b"input")
    os.link(src, tmp_path / "hard.npz")
    (tmp_path / "soft.npz").symlink_to(src)
    for name in ("in.npz", "hard.npz", "soft.npz", "./sub/../in.npz"):
        (tmp_path / "sub").mkdir(exist_ok=True)
        with pytest.raises(sp.OutputError, match=r"it is also an input \(--synergies\)"):
            check_writable(tmp_path / name, inputs={"--synergies": src})
    check_writable(tmp_path / "elsewhere.npz", inputs={"--synergies": src, "--robot": None})


def test_input_files_are_described_as_what_they_are(tmp_path: Path) -> None:
    os.mkfifo(tmp_path / "fifo")
    (tmp_path / "dir").mkdir()
    (tmp_path / "big").write_bytes(b"x" * 100)
    cases = {"missing": "does not exist", "fifo": "is a FIFO", "dir": "is a folder"}
    for name, match in cases.items():
        with pytest.raises(sp.InvalidInputError, match=match):
            check_input_file(tmp_path / name, "test file")
    with pytest.raises(sp.SynergyFileError, match="100 bytes, more than the 10 bytes"):
        check_input_file(tmp_path / "big", "test file", error=sp.SynergyFileError, max_bytes=10)
    assert check_input_file(tmp_path / "big", "test file") == tmp_path / "big"


def test_save_refuses_what_load_would_refuse(small_set: SynergySet, tmp_path: Path) -> None:
    empty = SynergySet(small_set.robot, small_set.phi[:0], small_set.theta[np.arange(0)], small_set.q0, 1.0)
    with pytest.raises(sp.InvalidInputError, match="without synergies"):
        sp.save(empty, tmp_path / "empty.npz")
    bad = SynergySet(small_set.robot, small_set.phi * np.nan, small_set.theta, small_set.q0, 1.0)
    with pytest.raises(sp.InvalidInputError, match="phi holds NaN"):
        sp.save(bad, tmp_path / "nan.npz")
    with pytest.raises(sp.InvalidInputError, match="not plain JSON"):
        sp.save(small_set.with_info(note=object()), tmp_path / "obj.npz")
    with pytest.raises(sp.InvalidInputError, match="writes a SynergySet"):
        sp.save("not a set", tmp_path / "str.npz")  # type: ignore[arg-type]
    with pytest.raises(sp.InvalidInputError, match="at least one synergy"):
        small_set.subset([])
    assert list(tmp_path.iterdir()) == []
