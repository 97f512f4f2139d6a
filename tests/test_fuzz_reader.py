"""Fuzzing the synergy-file reader.

1. Bytes: random byte flips and truncations of a real file (300 seeded cases). Each either loads a
   set identical to the original or raises :class:`SynergyFileError`: never another exception, never a
   hang (each case has its own time limit).
2. Metadata: random fields of the JSON metadata replaced by hostile values and the file written
   again, so the zip checksums hold (150 seeded cases). Loading then gives a set or one of the
   package's errors, and ``synergy-pin info`` exits 0 or 2 with one line.
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import synergy_pin as sp
from hostile import run_inprocess
from synergy_pin.synergies import SynergySet

N_BYTE_CASES = 300
N_META_CASES = 150


@pytest.fixture(scope="module")
def original(tmp_path_factory: pytest.TempPathFactory) -> tuple[bytes, SynergySet]:
    arm = sp.Robot.load("planar_arm_2dof")
    with warnings.catch_warnings():  # a set this small misses some held-out reaches, and says so
        warnings.simplefilter("ignore", sp.SynergyPinWarning)
        result = sp.synthesize(arm, sp.Exploration("random", 10, 1.0, 60), sp.DevelopmentSettings(1e-2, 3, 16), held_out=4)
    path = Path(tmp_path_factory.mktemp("fuzz")) / "set.npz"
    sp.save(result.synergies, path)
    return path.read_bytes(), sp.load(path)


def _same(a: SynergySet, b: SynergySet) -> bool:
    return (
        all(np.array_equal(x, y) for x, y in ((a.phi, b.phi), (a.theta.q, b.theta.q), (a.theta.v, b.theta.v),
                                              (a.theta.a, b.theta.a), (a.t, b.t), (a.q0, b.q0)))
        and a.duration == b.duration and a.info == b.info and a.robot.fingerprint == b.robot.fingerprint
    )


def _mutate(data: bytes, rng: np.random.Generator) -> bytes:
    """Flips aimed at the zip's own records (not covered by its checksums), anywhere, or a truncation."""
    out = bytearray(data)
    central = data.find(b"PK\x01\x02")
    local = [i for i in range(len(data)) if data.startswith(b"PK\x03\x04", i)]
    kind = rng.choice(["central", "local", "anywhere", "truncate", "flip-and-truncate"], p=[0.35, 0.2, 0.15, 0.15, 0.15])
    for _ in range(int(rng.integers(1, 4)) if kind != "truncate" else 0):
        if kind == "central":  # the central directory and the end record
            at = int(rng.integers(central, len(out)))
        elif kind == "local":  # a member's local header (30 bytes, its name, then the .npy header)
            start = local[int(rng.integers(len(local)))]
            at = start + int(rng.integers(0, 30 + 12 + 128))
        else:
            at = int(rng.integers(len(out)))
        if at < len(out):
            out[at] ^= int(rng.integers(1, 256)) if rng.random() < 0.5 else 1 << int(rng.integers(8))
    if kind in ("truncate", "flip-and-truncate"):
        out = out[: int(rng.integers(len(out)))]
    return bytes(out)


@pytest.mark.timeout(30)
@pytest.mark.parametrize("seed", range(N_BYTE_CASES))
def test_damaged_bytes_load_identically_or_raise_synergy_file_error(
    seed: int, original: tuple[bytes, SynergySet], tmp_path: Path
) -> None:
    data, syn = original
    rng = np.random.default_rng(seed)
    path = tmp_path / "fuzzed.npz"
    path.write_bytes(_mutate(data, rng))
    robot = syn.robot if seed % 2 else None  # odd cases skip loading the recorded robot
    try:
        loaded = sp.load(path, robot)
    except sp.SynergyFileError:
        return
    assert _same(loaded, syn), "a damaged file loaded as a different set"


HOSTILE_VALUES: list[Any] = [
    None, True, 0, -1, 1.5, 1e308, -1e308, "", "x", "1.0", [], [1, "a"], {}, {"a": {"b": [None]}},
    [[[[[[]]]]]], "\u0000", "../../../etc/passwd", "/dev/zero", 2**70,
]


def _paths(node: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    out = [prefix] if prefix else []
    if isinstance(node, dict):
        for k, v in node.items():
            out += _paths(v, prefix + (k,))
    elif isinstance(node, list) and len(node) <= 4:
        for i, v in enumerate(node):
            out += _paths(v, prefix + (i,))
    return out


@pytest.mark.timeout(60)
@pytest.mark.parametrize("seed", range(N_META_CASES))
def test_hostile_metadata_values_load_or_raise_the_packages_errors(
    seed: int, original: tuple[bytes, SynergySet], tmp_path: Path, capsys: Any
) -> None:
    data, syn = original
    src = tmp_path / "orig.npz"
    src.write_bytes(data)
    with np.load(src, allow_pickle=False) as npz:
        arrays = {k: npz[k] for k in npz.files}
    meta = json.loads(str(arrays.pop("metadata")[()]))
    rng = np.random.default_rng(10_000 + seed)
    paths = [p for p in _paths(meta) if p[0] not in ("format",)]
    for _ in range(int(rng.integers(1, 4))):
        path = paths[int(rng.integers(len(paths)))]
        node = meta
        try:
            for key in path[:-1]:
                node = node[key]
            node[path[-1]] = HOSTILE_VALUES[int(rng.integers(len(HOSTILE_VALUES)))]
        except (KeyError, IndexError, TypeError):  # an earlier replacement removed this path
            continue
    fuzzed = tmp_path / "fuzzed.npz"
    np.savez(fuzzed, **arrays, metadata=np.array(json.dumps(meta)))
    try:
        sp.load(fuzzed, syn.robot if seed % 2 else None)
    except sp.SynergyPinError:
        pass
    rc, out, err = run_inprocess(["info", str(fuzzed)], capsys)
    assert rc in (0, 2), (rc, err)
    assert "Traceback" not in err
    if rc == 2:
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("synergy-pin: error: "), err
