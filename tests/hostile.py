"""Building blocks of the hostile-input catalogue (tests/test_hostile.py): files made to break things.

Every hostile file is generated in a temporary folder. :func:`snapshot`
records everything in that folder (names, bytes, modes, device numbers) so a
test can assert that a refused command changed nothing: no output file, no
stray temporary file, every earlier file byte-identical, devices still devices.
"""

from __future__ import annotations

import io
import json
import os
import stat
import subprocess
import sys
import zipfile
from pathlib import Path
from typing import Any, Callable

import numpy as np

from synergy_pin.robot import MODELS_DIR

ARM_URDF = (MODELS_DIR / "planar_arm_2dof.urdf").read_text()
EARLIER = b"an earlier result that must survive\n"
IS_ROOT = hasattr(os, "geteuid") and os.geteuid() == 0


# ------------------------------------------------------------------ running
def run_inprocess(argv: list[str], capsys: Any) -> tuple[int, str, str]:
    """``synergy-pin argv`` through :func:`synergy_pin.cli.main`; an uncaught exception fails the test."""
    from synergy_pin import cli

    try:
        rc = cli.main(argv)
    except SystemExit as exc:  # argparse's usage errors
        rc = exc.code if isinstance(exc.code, int) else 1
    out, err = capsys.readouterr()
    return rc, out, err


def run_process(argv: list[str], timeout: float = 120) -> tuple[int, str, str]:
    """``synergy-pin argv`` as a separate process (a segfault shows as a negative return code)."""
    env = dict(os.environ, SYNERGY_PIN_THREADS="1")
    proc = subprocess.run([sys.executable, "-m", "synergy_pin", *argv], capture_output=True, text=True,
                          timeout=timeout, env=env)
    return proc.returncode, proc.stdout, proc.stderr


def snapshot(folder: Path) -> dict[str, tuple[Any, ...]]:
    """Everything under ``folder``: regular files by content and mode, links by target, devices by number."""
    out: dict[str, tuple[Any, ...]] = {}
    for root, dirs, files in os.walk(folder, followlinks=False):
        for name in dirs + files:
            path = Path(root, name)
            st = os.lstat(path)
            rel = str(path.relative_to(folder))
            if stat.S_ISREG(st.st_mode):
                out[rel] = ("file", path.read_bytes(), stat.S_IMODE(st.st_mode))
            elif stat.S_ISLNK(st.st_mode):
                out[rel] = ("link", os.readlink(path))
            elif stat.S_ISCHR(st.st_mode) or stat.S_ISBLK(st.st_mode):
                out[rel] = ("device", stat.S_IFMT(st.st_mode), st.st_rdev)
            else:
                out[rel] = (stat.filemode(st.st_mode)[0],)
    return out


# --------------------------------------------------------------- hostile files
class Workspace:
    """A temporary folder with a valid synergy set in it, and makers of hostile files."""

    def __init__(self, tmp: Path, good_set: Path) -> None:
        self.tmp = tmp
        self.good = tmp / "set.npz"
        self.good.write_bytes(good_set.read_bytes())
        self.out = tmp / "out.npz"  # the usual output path, holding an earlier result
        self.out.write_bytes(EARLIER)
        self.map = tmp / "map.npz"  # a learned map of the set, when the fixture made one
        if (good_set.parent / "map.npz").is_file():
            self.map.write_bytes((good_set.parent / "map.npz").read_bytes())

    def path(self, name: str) -> str:
        return str(self.tmp / name)

    def write(self, name: str, data: str | bytes) -> str:
        p = self.tmp / name
        p.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(data, str):
            p.write_text(data)
        else:
            p.write_bytes(data)
        return str(p)

    def urdf(self, name: str, text: str, card: Any = None) -> str:
        """A URDF file, with a side-car model card ``name.json`` when ``card`` is given (text or JSON data)."""
        path = self.write(name, text)
        if card is not None:
            self.write(Path(name).with_suffix(".json").name, card if isinstance(card, str) else json.dumps(card))
        return path

    def arrays_and_meta(self) -> tuple[dict[str, Any], dict[str, Any]]:
        with np.load(self.good, allow_pickle=False) as npz:  # our own valid file
            arrays = {k: npz[k] for k in npz.files}
        meta = json.loads(str(arrays.pop("metadata")[()]))
        return arrays, meta

    def synergy_file(self, name: str, change: Callable[[dict[str, Any], dict[str, Any]], Any]) -> str:
        """A copy of the valid set after ``change(arrays, meta)`` (which edits in place, or returns raw metadata text)."""
        arrays, meta = self.arrays_and_meta()
        raw = change(arrays, meta)
        text = raw if isinstance(raw, str) else json.dumps(meta)
        p = self.tmp / name
        with open(p, "wb") as fh:
            np.savez(fh, **arrays, metadata=np.array(text))
        return str(p)

    def learned_map(self, name: str, change: Callable[[dict[str, Any], dict[str, Any]], Any]) -> str:
        """A copy of the learned map after ``change(arrays, meta)`` (as :meth:`synergy_file`)."""
        with np.load(self.map, allow_pickle=False) as npz:
            arrays = {k: npz[k] for k in npz.files}
        meta = json.loads(str(arrays.pop("metadata")[()]))
        raw = change(arrays, meta)
        p = self.tmp / name
        with open(p, "wb") as fh:
            np.savez(fh, **arrays, metadata=np.array(raw if isinstance(raw, str) else json.dumps(meta)))
        return str(p)

    def recorded(self, name: str, source: str) -> str:
        """A valid set whose metadata says it was made for the robot file ``source``."""
        def change(arrays: dict[str, Any], meta: dict[str, Any]) -> None:
            meta["robot"]["source"] = source
            meta["robot"]["source_kind"] = "file"
        return self.synergy_file(name, change)

    def zip_of(self, name: str, members: dict[str, bytes], compression: int = zipfile.ZIP_STORED) -> str:
        p = self.tmp / name
        with zipfile.ZipFile(p, "w", compression) as zf:
            for member, data in members.items():
                zf.writestr(member, data)
        return str(p)

    def members(self) -> dict[str, bytes]:
        """The valid set's zip members, by name."""
        with zipfile.ZipFile(self.good) as zf:
            return {n: zf.read(n) for n in zf.namelist()}

    def device(self, name: str, major: int, minor: int) -> str:
        """A character device node: a copy of /dev/null (1, 3) or /dev/full (1, 7). Needs root."""
        p = self.tmp / name
        os.mknod(p, 0o666 | stat.S_IFCHR, os.makedev(major, minor))
        return str(p)

    def fifo(self, name: str) -> str:
        p = self.tmp / name
        os.mkfifo(p)
        return str(p)

    def socket(self, name: str) -> str:
        import socket

        p = self.tmp / name
        s = socket.socket(socket.AF_UNIX)
        s.bind(str(p))
        s.close()
        return str(p)

    def folder(self, name: str) -> str:
        p = self.tmp / name
        p.mkdir()
        return str(p)

    def symlink(self, name: str, target: str) -> str:
        p = self.tmp / name
        os.symlink(target, p)
        return str(p)

    def sparse(self, name: str, size: int) -> str:
        """A file of ``size`` bytes that takes no disk space."""
        p = self.tmp / name
        with open(p, "wb") as fh:
            fh.truncate(size)
        return str(p)


def npy_bytes(array: np.ndarray) -> bytes:
    """``array`` as the bytes of a ``.npy`` file (object arrays pickled, as a hostile file would be)."""
    buf = io.BytesIO()
    np.save(buf, array, allow_pickle=True)
    return buf.getvalue()


def npy_claiming(data: bytes, shape: tuple[int, ...]) -> bytes:
    """The ``.npy`` bytes ``data`` with a header that declares ``shape`` instead (same dtype, same data)."""
    buf = io.BytesIO(data)
    version = np.lib.format.read_magic(buf)
    read = np.lib.format.read_array_header_1_0 if version == (1, 0) else np.lib.format.read_array_header_2_0
    _, fortran, dtype = read(buf)
    body = data[buf.tell():]
    out = io.BytesIO()
    np.lib.format.write_array_header_1_0(out, {"descr": np.lib.format.dtype_to_descr(dtype),
                                               "fortran_order": fortran, "shape": shape})
    return out.getvalue() + body


# ------------------------------------------------------------------ URDF texts
def link(name: str) -> str:
    return (f'<link name="{name}"><inertial><mass value="1"/>'
            '<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>')


def joint(name: str, parent: str | None, child: str | None, kind: str = "revolute") -> str:
    p = f'<parent link="{parent}"/>' if parent is not None else ""
    c = f'<child link="{child}"/>' if child is not None else ""
    limit = '<limit lower="-1" upper="1" effort="10" velocity="1"/>' if kind in ("revolute", "prismatic") else ""
    return f'<joint name="{name}" type="{kind}">{p}{c}<axis xyz="0 0 1"/>{limit}</joint>'


def robot(*parts: str, name: str = "hostile") -> str:
    return f'<?xml version="1.0"?>\n<robot name="{name}">\n' + "\n".join(parts) + "\n</robot>\n"


def arm_with(extra: str) -> str:
    """The bundled planar arm with ``extra`` elements added."""
    return ARM_URDF.replace("</robot>", extra + "\n</robot>")


BILLION_LAUGHS = """<?xml version="1.0"?>
<!DOCTYPE robot [
 <!ENTITY a "ha">
 <!ENTITY b "&a;&a;&a;&a;&a;&a;&a;&a;&a;&a;">
 <!ENTITY c "&b;&b;&b;&b;&b;&b;&b;&b;&b;&b;">
 <!ENTITY d "&c;&c;&c;&c;&c;&c;&c;&c;&c;&c;">
 <!ENTITY e "&d;&d;&d;&d;&d;&d;&d;&d;&d;&d;">
 <!ENTITY f "&e;&e;&e;&e;&e;&e;&e;&e;&e;&e;">
 <!ENTITY g "&f;&f;&f;&f;&f;&f;&f;&f;&f;&f;">
 <!ENTITY h "&g;&g;&g;&g;&g;&g;&g;&g;&g;&g;">
]>
<robot name="&h;"><link name="a"/></robot>
"""

EXTERNAL_ENTITY = """<?xml version="1.0"?>
<!DOCTYPE robot [<!ENTITY secret SYSTEM "file:///etc/passwd">]>
<robot name="x"><link name="&secret;"/></robot>
"""
