"""Saved synergy sets and solved reaches: ``.npz`` files with JSON metadata.

Synergy set layout (format version 1), all arrays float64, read with ``allow_pickle=False``:

- ``phi``: (K, N+1, nv) synergies [N·m]; ``theta_q``, ``theta_v``, ``theta_a``:
  (K, N+1, nv) responses and their derivatives; ``t``: (N+1,) [s]; ``q0``: (nv,);
- ``metadata``: a JSON string with the format version, the robot (source,
  end effector, locked joints, dynamics fingerprint), q0, T, N, and the set's
  provenance (exploration parameters, seed, proto-tasks, development history).

Files are written atomically: a crash never leaves a half-written set behind.
This module only persists; adapting a set to another body is
:meth:`SynergySet.adapt`, which :func:`load` calls when asked to.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import warnings
import zipfile
from pathlib import Path
from typing import Any, Sequence

import numpy as np
from numpy.typing import NDArray

from .exceptions import (
    FingerprintMismatchError,
    RobotLoadError,
    SynergyFileError,
    SynergyPinWarning,
)
from .fileio import atomic_path, check_writable, to_jsonable
from .robot import Robot
from .solver import Solution
from .solver.reach import PROJECTIONS
from .synergies import SynergySet
from .tonic import TONIC_MODES
from .trajectory import Trajectory

__all__ = ["save", "load", "read_metadata", "save_solutions", "FORMAT", "FORMAT_VERSION"]

FORMAT = "synergy-pin synergy set"
FORMAT_VERSION = 1
_ARRAYS = ("phi", "theta_q", "theta_v", "theta_a", "t", "q0")


def _robot_record(robot: Robot) -> dict[str, Any]:
    return {
        "source": robot.source_record,
        "source_kind": robot.source_kind,
        "name": robot.name,
        "end_effector": robot.end_effector,
        "locked_joints": list(robot.locked_joints),
        "fingerprint": robot.fingerprint,
        "nv": robot.nv,
        "joint_names": robot.joint_names,
        "workspace_span": robot.workspace_span,
    }


def save(syn: SynergySet, path: str | os.PathLike[str]) -> Path:
    """Write ``syn`` to ``path`` (``.npz``), atomically. Returns the path."""
    from . import __version__

    target = check_writable(path)
    meta = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "synergy_pin_version": __version__,
        "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "robot": _robot_record(syn.robot),
        "q0": syn.q0.tolist(),
        "duration": syn.duration,
        "n_steps": syn.n_steps,
        "n_synergies": syn.n_synergies,
        "tonic": syn.tonic,
        "projection": syn.projection,
        "info": syn.info,
    }
    arrays: dict[str, Any] = {
        "phi": syn.phi,
        "theta_q": syn.theta.q,
        "theta_v": syn.theta.v,
        "theta_a": syn.theta.a,
        "t": syn.t,
        "q0": syn.q0,
        "metadata": np.array(json.dumps(to_jsonable(meta))),
    }
    _write_npz(target, arrays)
    return target


def _write_npz(target: Path, arrays: dict[str, Any]) -> None:
    with atomic_path(target) as tmp:
        with open(tmp, "wb") as fh:
            np.savez(fh, **arrays)


def save_solutions(path: str | os.PathLike[str], solutions: Sequence[Solution]) -> Path:
    """Write solved reaches to ``path`` (``.npz``), atomically.

    Arrays, one row per reach: ``q_target`` (M, nv), ``ee_target`` (M, 3), ``a`` and ``b``
    (M, K) the combinators α and β, ``torques`` and ``torques_ideal`` (M, N+1, nv),
    the plan ``q_planned``/``v_planned``/``a_planned`` (M, N+1, nv), ``errors`` (M, 4)
    with columns I, P, F, F hand (NaN when not simulated), and, when every reach
    was simulated, ``q_forward``/``v_forward``/``a_forward``; ``t`` (N+1,) [s].
    """
    target = check_writable(path)
    sols = list(solutions)
    if not sols:
        raise SynergyFileError("no solutions to write")
    arrays: dict[str, Any] = {
        "t": sols[0].trajectory.t,
        "q_target": np.stack([s.q_target for s in sols]),
        "ee_target": np.stack([s.ee_target for s in sols]),
        "a": np.stack([s.alpha for s in sols]),
        "b": np.stack([s.beta for s in sols]),
        "torques": np.stack([s.torques for s in sols]),
        "torques_ideal": np.stack([s.torques_ideal for s in sols]),
        "q_planned": np.stack([s.trajectory.q[0] for s in sols]),
        "v_planned": np.stack([s.trajectory.v[0] for s in sols]),
        "a_planned": np.stack([s.trajectory.a[0] for s in sols]),
        "errors": np.array([[s.err_interpolation, s.err_projection,
                             np.nan if s.err_forward is None else s.err_forward,
                             np.nan if s.err_forward_ee is None else s.err_forward_ee] for s in sols]),
    }
    forward = [s.forward for s in sols]
    if all(f is not None for f in forward):
        arrays.update(
            q_forward=np.stack([f.q[0] for f in forward if f is not None]),
            v_forward=np.stack([f.v[0] for f in forward if f is not None]),
            a_forward=np.stack([f.a[0] for f in forward if f is not None]),
        )
    _write_npz(target, arrays)
    return target


def _read(path: Path) -> tuple[dict[str, NDArray[np.float64]], dict[str, Any]]:
    if not path.is_file():
        raise SynergyFileError(f"synergy file '{path}' does not exist")
    try:
        with np.load(path, allow_pickle=False) as npz:
            names = set(npz.files)
            missing = [k for k in (*_ARRAYS, "metadata") if k not in names]
            if missing:
                raise SynergyFileError(
                    f"'{path}' is not a synergy-pin synergy file (missing {', '.join(missing)})"
                )
            arrays = {k: np.asarray(npz[k]) for k in _ARRAYS}
            meta_raw = str(npz["metadata"][()])
    except SynergyFileError:
        raise
    except (zipfile.BadZipFile, EOFError, ValueError, OSError, KeyError) as exc:
        raise SynergyFileError(
            f"'{path}' is corrupt or truncated ({type(exc).__name__}: {exc}); write it again with "
            "'synergy-pin synthesize'"
        ) from None
    try:
        meta = json.loads(meta_raw)
    except json.JSONDecodeError as exc:
        raise SynergyFileError(f"'{path}' has unreadable metadata ({exc})") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise SynergyFileError(f"'{path}' is not a synergy-pin synergy file")
    if meta.get("format_version") != FORMAT_VERSION:
        raise SynergyFileError(
            f"'{path}' has format version {meta.get('format_version')}; this synergy-pin reads version {FORMAT_VERSION}"
        )
    return arrays, meta


def read_metadata(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The JSON metadata of a saved set (validated)."""
    return _read(Path(path))[1]


def _validate(path: Path, arrays: dict[str, NDArray[np.float64]], meta: dict[str, Any]) -> None:
    phi = arrays["phi"]
    if phi.ndim != 3 or phi.shape[0] < 1 or phi.shape[1] < 3:
        raise SynergyFileError(f"'{path}': phi has shape {phi.shape}, expected (K >= 1, N+1 >= 3, nv)")
    for k in ("theta_q", "theta_v", "theta_a"):
        if arrays[k].shape != phi.shape:
            raise SynergyFileError(f"'{path}': {k} has shape {arrays[k].shape}, expected {phi.shape} like phi")
    if arrays["t"].shape != (phi.shape[1],):
        raise SynergyFileError(f"'{path}': t has shape {arrays['t'].shape}, expected ({phi.shape[1]},)")
    if arrays["q0"].shape != (phi.shape[2],):
        raise SynergyFileError(f"'{path}': q0 has shape {arrays['q0'].shape}, expected ({phi.shape[2]},)")
    for k, a in arrays.items():
        if a.dtype != np.float64 or not np.all(np.isfinite(a)):
            raise SynergyFileError(f"'{path}': array {k} is not finite float64 data")
    t = arrays["t"]
    T = float(meta.get("duration", -1))
    if abs(t[0]) > 1e-12 or abs(t[-1] - T) > 1e-9 * max(T, 1) or np.ptp(np.diff(t)) > 1e-9 * T:
        raise SynergyFileError(f"'{path}': time grid does not match duration {T} s")


def _robot_from_meta(path: Path, meta: dict[str, Any]) -> Robot:
    rec = meta["robot"]
    try:
        with warnings.catch_warnings():  # its load findings were shown when the set was made
            warnings.simplefilter("ignore", SynergyPinWarning)
            return Robot.load(
                rec["source"],
                end_effector=rec.get("end_effector"),
                locked_joints=rec.get("locked_joints", []),
                q0=meta["q0"],
                workspace_span=rec.get("workspace_span"),
            )
    except RobotLoadError as exc:
        raise SynergyFileError(
            f"'{path}' was made for robot '{rec['source']}', which cannot be loaded here ({exc}); "
            "pass the robot explicitly"
        ) from None


def load(path: str | os.PathLike[str], robot: Robot | None = None, *, adapt: bool = False) -> SynergySet:
    """Read a saved set. ``robot`` defaults to the one recorded in the file.

    A robot whose dynamics fingerprint differs from the file's is refused with
    :class:`FingerprintMismatchError`, unless ``adapt=True``: then the
    synergies are re-derived for the new body with :meth:`SynergySet.adapt`,
    Φ = D_new(Θ) (the paper's synergies that evolve with the body).
    """
    p = Path(path)
    arrays, meta = _read(p)
    _validate(p, arrays, meta)
    rob = robot if robot is not None else _robot_from_meta(p, meta)
    nv = arrays["phi"].shape[2]
    if rob.nv != nv:
        raise FingerprintMismatchError(
            f"'{p}' holds synergies for {nv} joints but robot '{rob.source}' has {rob.nv}"
        )
    theta = Trajectory(arrays["t"], arrays["theta_q"], arrays["theta_v"], arrays["theta_a"])
    info = dict(meta.get("info", {}))
    q0 = arrays["q0"]
    tonic = meta.get("tonic", "none")  # sets written before tonic torques existed are the paper's
    if tonic not in TONIC_MODES:
        raise SynergyFileError(f"'{p}' records an unknown tonic mode {tonic!r}; this synergy-pin knows {', '.join(TONIC_MODES)}")
    projection = meta.get("projection", "l2")  # sets written before weighted projections existed are the paper's
    if projection not in PROJECTIONS:
        raise SynergyFileError(f"'{p}' records an unknown projection {projection!r}; this synergy-pin knows {', '.join(PROJECTIONS)}")
    expected = meta["robot"]["fingerprint"]
    if rob.fingerprint != expected:
        if not adapt:
            raise FingerprintMismatchError(
                f"'{p}' was synthesized for a body with dynamics fingerprint {expected} "
                f"('{meta['robot']['source']}'), but robot '{rob.source}' has {rob.fingerprint}; "
                "re-derive the synergies for this body with synergy_pin.load(path, robot, adapt=True) "
                "or 'synergy-pin adapt'"
            )
        # Only Θ carries over (Φ belongs to the old body); record the old body's fingerprint, not rob's.
        old = SynergySet(rob, arrays["phi"], theta, q0, float(meta["duration"]), info, tonic, projection)
        return old.adapt(rob).with_info(adapted_from_fingerprint=expected)
    return SynergySet(rob, arrays["phi"], theta, rob.check_configuration("q0", q0), float(meta["duration"]), info, tonic,
                      projection)
