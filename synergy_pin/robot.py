"""Loading a fixed-base arm and describing its joint space.

A :class:`Robot` wraps a Pinocchio model with what the synergy method needs:
joint limits, the end-effector frame, a default start posture and a stable
fingerprint of the dynamics.

Joint coordinates
-----------------
Every array of configurations in synergy-pin has ``nv`` columns: one scalar
coordinate per degree of freedom. For revolute and prismatic joints this is
Pinocchio's own ``q``. A ``continuous`` joint (Pinocchio stores it as
``(cos θ, sin θ)``, ``nq = 2``, ``nv = 1``) is represented by its *unwrapped*
angle θ, i.e. ``q = pin.integrate(model, pin.neutral(model), x)``. All joints we
accept live on abelian groups (R or SO(2)), so this chart is a global covering
in which velocities and accelerations are plain time derivatives and linear
combinations of trajectories make sense. Joints without that property
(spherical, planar, free-flyer, ...) are rejected with a clear message.
"""

from __future__ import annotations

import hashlib
import json
import os
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from .exceptions import InvalidInputError, RobotLoadError, UnsupportedJointError

__all__ = ["Robot", "bundled_models", "MODELS_DIR"]


def _models_dir() -> Path:
    """Folder holding the bundled URDFs (inside the wheel, or the source tree)."""
    here = Path(__file__).resolve().parent
    for candidate in (here / "_models", here.parent / "models"):
        if candidate.is_dir():
            return candidate
    return here.parent / "models"


MODELS_DIR: Path = _models_dir()

# Sensible defaults for the example-robot-data arms we test against. ``lock`` lists
# joints frozen with ``pin.buildReducedModel`` (grippers are not part of reaching).
# ``q0`` is a "ready" posture in joint coordinates (nv values; continuous joints
# as unwrapped angles): hand in front of the base with the elbow bent (the arms'
# usual "ready" poses), every joint at least ``workspace_span`` inside its limits
# and the hand Jacobian well conditioned (smallest/largest singular value 0.41
# for ur5, 0.49 panda, 0.65 kinova, 0.42 z1). ``workspace_span`` [rad] is
# the half-width of the joint box around q0 that exploration, development grids
# and held-out reaches cover. example-robot-data's own postures are poor starts:
# ur5's is stretched out near a singularity, kinova's lies outside its joint
# limits (it would be clipped onto them) and z1's sits 0.26 rad from two limits.
ERD_DEFAULTS: dict[str, dict[str, Any]] = {
    "ur3": {"end_effector": "tool0"},
    "ur5": {
        "end_effector": "tool0",
        "q0": [0.0, -1.5707963267948966, 1.5707963267948966, -1.5707963267948966, -1.5707963267948966, 0.0],
        "workspace_span": 0.5,
    },
    "ur10": {"end_effector": "tool0"},
    "panda": {
        "end_effector": "panda_hand_tcp",
        "lock": ["panda_finger_joint1", "panda_finger_joint2"],
        "q0": [0.0, -0.7853981633974483, 0.0, -2.356194490192345, 0.0, 1.5707963267948966, 0.7853981633974483],
        "workspace_span": 0.5,
    },
    "kinova": {
        "end_effector": "j2s6s200_end_effector",
        "q0": [-1.5707963267948966, 3.3, 1.9, 0.0, 4.6, 0.0],
        "workspace_span": 0.5,
    },
    "z1": {
        "end_effector": "gripperStator",
        "lock": ["jointGripper"],
        "q0": [0.0, 1.5, -1.0, -0.54, 0.0, 0.0],
        "workspace_span": 0.5,
    },
    "double_pendulum": {"end_effector": "link2"},
    "double_pendulum_continuous": {"end_effector": "link2"},
}

_FLOATING = ("FreeFlyer", "Planar")


def names_a_file(source: str) -> bool:
    """True when a robot source is written as a file path (an extension or a folder in it)."""
    return Path(source).suffix.lower() in (".urdf", ".xml") or os.sep in source or "/" in source


def bundled_models() -> list[str]:
    """Names of the URDFs shipped in ``models/`` (without the extension)."""
    return sorted(p.stem for p in MODELS_DIR.glob("*.urdf"))


def _default_threads() -> int:
    env = os.environ.get("SYNERGY_PIN_THREADS")
    if env:
        try:
            return max(1, int(env))
        except ValueError:
            pass
    return max(1, os.cpu_count() or 1)


@dataclass(frozen=True)
class _Chart:
    """Index maps between joint coordinates x (nv) and Pinocchio's q (nq)."""

    nq: int
    nv: int
    lin_q: NDArray[np.intp]  # q entries that equal an x entry
    lin_v: NDArray[np.intp]  # the matching x entries
    cos_q: NDArray[np.intp]  # q entries holding cos(theta) of a continuous joint
    sin_q: NDArray[np.intp]
    cont_v: NDArray[np.intp]  # x entries that are unwrapped continuous angles

    @property
    def identity(self) -> bool:
        return self.nq == self.nv and self.cont_v.size == 0


@dataclass
class Robot:
    """A fixed-base arm ready for synergy synthesis.

    Build one with :meth:`Robot.load`. Attributes:

    - ``model``: the Pinocchio model (possibly reduced by locked joints);
    - ``visual_model``: its visual geometry, or ``None`` if meshes could not load;
    - ``end_effector`` / ``ee_frame_id``: the frame whose position is reached for;
    - ``q0``: (nv,) default start posture in joint coordinates [rad | m];
    - ``lower`` / ``upper``: (nv,) joint limits [rad | m] (``±inf`` when unbounded);
    - ``angular``: (nv,) True where the coordinate is an angle (differences wrap);
    - ``continuous``: (nv,) True for unbounded (``continuous``) joints;
    - ``task_axes``: world axes (0=x, 1=y, 2=z) along which the end effector can move;
    - ``source``: how the robot was named when loaded (path or example-robot-data name);
    - ``workspace_span``: half-width [rad | m] of the joint box around ``q0`` that
      exploration, development grids and held-out reaches cover (``None``: the
      whole joint range). See :meth:`workspace_box`.
    """

    model: pin.Model
    visual_model: Any
    source: str
    end_effector: str
    q0: NDArray[np.float64]
    locked_joints: tuple[str, ...] = ()
    n_threads: int = field(default_factory=_default_threads)
    urdf_path: str | None = None
    package_dirs: tuple[str, ...] = ()
    workspace_span: float | None = None

    # ------------------------------------------------------------------ loading
    @classmethod
    def load(
        cls,
        source: str | os.PathLike[str],
        end_effector: str | None = None,
        *,
        locked_joints: Sequence[str] | None = None,
        q0: ArrayLike | None = None,
        n_threads: int | None = None,
        workspace_span: float | None = None,
    ) -> "Robot":
        """Load a fixed-base arm.

        Parameters
        ----------
        source:
            a URDF file path, the name of a bundled model (see
            :func:`bundled_models`, e.g. ``"planar_arm_2dof"``) or an
            example-robot-data name (``"ur5"``, ``"panda"``, ...).
        end_effector:
            name of the frame to reach with; defaults to the model card's choice,
            else the last frame of the chain.
        locked_joints:
            joints frozen at their start value with ``pin.buildReducedModel``
            (e.g. gripper fingers). ``None`` uses the model's default list
            (``[]`` locks nothing).
        q0:
            (nv,) start posture [rad | m] in the (reduced) joint coordinates;
            defaults to the model card's posture.
        n_threads:
            threads for the batched dynamics (default: all cores, or
            ``$SYNERGY_PIN_THREADS``).
        workspace_span:
            half-width [rad | m] of the region around ``q0`` to work in; default:
            the model card's value, else the whole joint range.
        """
        src = os.fspath(source)
        card: dict[str, Any] = {}
        visual = None
        urdf_path: str | None = None
        package_dirs: list[str] = []
        q_ref: NDArray[np.float64] | None = None
        path = Path(src)
        if names_a_file(src) or path.is_file():
            if not path.is_file():
                raise RobotLoadError(
                    f"URDF file '{src}' does not exist; give a path to a .urdf file, "
                    f"a bundled model ({', '.join(bundled_models())}) or an "
                    "example-robot-data name such as 'ur5'"
                )
            urdf_path = str(path.resolve())
            card = _read_card(path)
            package_dirs = [str(path.resolve().parent), str(path.resolve().parent.parent)]
            model, visual = _build_from_urdf(urdf_path, package_dirs)
        elif src in bundled_models():
            bundled = MODELS_DIR / f"{src}.urdf"
            urdf_path = str(bundled)
            card = _read_card(bundled)
            package_dirs = [str(MODELS_DIR)]
            model, visual = _build_from_urdf(urdf_path, package_dirs)
        else:
            model, visual, q_ref, urdf_path, package_dirs = _load_erd(src)
            card = dict(ERD_DEFAULTS.get(src, {}))

        _reject_floating(model, src)
        if q_ref is None:
            q_ref = pin.neutral(model)

        lock = list(card.get("lock", [])) if locked_joints is None else list(locked_joints)
        if lock:
            model, visual, q_ref = _lock_joints(model, visual, lock, q_ref, src)
        _check_joint_types(model, src)

        chart = _make_chart(model)
        ee = end_effector if end_effector is not None else card.get("end_effector")
        if ee is None:
            ee = _default_end_effector(model)
        names = [f.name for f in model.frames]
        if ee not in names:
            # model.getFrameId silently returns nframes for unknown names.
            bodies = [f.name for f in model.frames if f.type in (pin.FrameType.BODY, pin.FrameType.OP_FRAME)]
            raise RobotLoadError(
                f"end-effector frame '{ee}' is not in {src}; choose one of: "
                + ", ".join(bodies[-8:])
            )

        if q0 is None:
            if "q0" in card:
                q0_arr = np.asarray(card["q0"], dtype=float)
            else:
                q0_arr = _to_coordinates(chart, q_ref)
        else:
            q0_arr = np.asarray(q0, dtype=float)
        robot = cls(
            model=model,
            visual_model=visual,
            source=src,
            end_effector=ee,
            q0=np.zeros(model.nv),
            locked_joints=tuple(lock),
            n_threads=n_threads if n_threads is not None else _default_threads(),
            urdf_path=urdf_path,
            package_dirs=tuple(package_dirs),
            workspace_span=_span(workspace_span if workspace_span is not None else card.get("workspace_span")),
        )
        # Start postures from example-robot-data may sit on or just outside a limit.
        if q0 is None:
            q0_arr = np.clip(q0_arr, robot.lower, robot.upper)
        robot.q0 = robot.check_configuration("q0", q0_arr)
        return robot

    def __post_init__(self) -> None:
        from .threads import limit_blas_threads

        limit_blas_threads()
        self._chart = _make_chart(self.model)
        self.data = self.model.createData()
        self.pool = pin.ModelPool(self.model, self.n_threads)
        self.ee_frame_id = _frame_index(self.model, self.end_effector)
        lo, hi = _limits(self.model, self._chart)
        self.lower: NDArray[np.float64] = lo
        self.upper: NDArray[np.float64] = hi
        self.angular: NDArray[np.bool_] = _angular_mask(self.model)
        self.continuous: NDArray[np.bool_] = np.zeros(self.model.nv, dtype=bool)
        self.continuous[self._chart.cont_v] = True
        self.damping: NDArray[np.float64] = np.array(self.model.damping, dtype=float).copy()
        self._has_damping = bool(np.any(self.damping != 0.0))
        self._call_threads: Any = None  # dynamics' thread policy for one-off batched calls
        self._any_angular = bool(np.any(self.angular))
        self.task_axes: tuple[int, ...] = self._find_task_axes()
        self._fingerprint: str | None = None

    # ---------------------------------------------------------------- properties
    @property
    def nv(self) -> int:
        """Number of degrees of freedom (= number of joint coordinates)."""
        return int(self.model.nv)

    @property
    def name(self) -> str:
        return str(self.model.name)

    @property
    def has_damping(self) -> bool:
        return self._has_damping

    @property
    def is_planar(self) -> bool:
        """True when the end effector moves in a plane (2 task axes)."""
        return len(self.task_axes) == 2

    @property
    def fingerprint(self) -> str:
        """Stable hash of the dynamics: kinematic tree, inertias, limits, damping, gravity.

        Two robots with the same fingerprint have the same ``D``; synergy files
        record it so they are not silently reused on another body.
        """
        if self._fingerprint is None:
            self._fingerprint = dynamics_fingerprint(self.model)
        return self._fingerprint

    def finite_limits(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Joint limits with unbounded joints replaced by ``q0 ± π``: (nv,), (nv,)."""
        lo = np.where(np.isfinite(self.lower), self.lower, self.q0 - np.pi)
        hi = np.where(np.isfinite(self.upper), self.upper, self.q0 + np.pi)
        return lo, hi

    def workspace_box(self, margin: float = 0.0) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Joint box (nv,), (nv,) [rad | m] of the region to work in.

        The joint limits (unbounded joints: ``q0 ± π``) intersected with
        ``q0 ± workspace_span``, then shrunk by ``margin`` (a fraction of each
        side's width) at both ends.
        """
        lo, hi = self.finite_limits()
        if self.workspace_span is not None:
            lo = np.maximum(lo, self.q0 - self.workspace_span)
            hi = np.minimum(hi, self.q0 + self.workspace_span)
        width = hi - lo
        return lo + margin * width, hi - margin * width

    # ------------------------------------------------------------------- charts
    def to_configuration(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """Joint coordinates (..., nv) -> Pinocchio configurations (..., nq).

        Same as ``pin.integrate(model, pin.neutral(model), x)`` per sample, but
        vectorised; tests check it against ``pin.integrate``.
        """
        c = self._chart
        if c.identity:
            return x
        q = np.empty(x.shape[:-1] + (c.nq,))
        q[..., c.lin_q] = x[..., c.lin_v]
        q[..., c.cos_q] = np.cos(x[..., c.cont_v])
        q[..., c.sin_q] = np.sin(x[..., c.cont_v])
        return q

    def from_configuration(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        """Pinocchio configurations (..., nq) -> joint coordinates (..., nv).

        Continuous-joint angles come back wrapped to (-π, π].
        """
        c = self._chart
        if c.identity:
            return np.array(q, dtype=float)
        x = np.empty(q.shape[:-1] + (c.nv,))
        x[..., c.lin_v] = q[..., c.lin_q]
        x[..., c.cont_v] = np.arctan2(q[..., c.sin_q], q[..., c.cos_q])
        return x

    def difference(self, a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
        """``a - b`` with angle differences wrapped to (-π, π]: (..., nv) -> (..., nv)."""
        d = np.asarray(a, dtype=float) - np.asarray(b, dtype=float)
        if self._any_angular:
            wrapped = np.pi - np.mod(np.pi - d, 2.0 * np.pi)
            d = np.where(self.angular, wrapped, d)
        return d

    # -------------------------------------------------------------- validation
    def check_configuration(self, name: str, x: ArrayLike, *, tol: float = 1e-9) -> NDArray[np.float64]:
        """Validate a (nv,) posture: right size, finite, inside the joint limits."""
        from .validation import as_float_array

        arr = as_float_array(name, x, (self.nv,), hint=f"{self.name} has {self.nv} joints")
        bad = np.flatnonzero((arr < self.lower - tol) | (arr > self.upper + tol))
        if bad.size:
            j = int(bad[0])
            raise InvalidInputError(
                f"{name}[{j}] = {arr[j]:.6g} is outside the limits of joint "
                f"'{self.joint_names[j]}' [{self.lower[j]:.6g}, {self.upper[j]:.6g}]; "
                "choose a posture inside the joint limits"
            )
        return arr

    @property
    def joint_names(self) -> list[str]:
        """Name of the joint owning each of the nv coordinates."""
        out: list[str] = []
        for j in range(1, self.model.njoints):
            out += [self.model.names[j]] * self.model.joints[j].nv
        return out

    # ---------------------------------------------------------------- geometry
    def _find_task_axes(self) -> tuple[int, ...]:
        """World axes the end effector moves along, from 64 sampled postures."""
        from .kinematics import ee_positions

        rng = np.random.default_rng(0)  # fixed: a property of the body, not of a run
        lo, hi = self.finite_limits()
        xs = lo + (hi - lo) * rng.random((64, self.nv))
        p = ee_positions(self, xs)
        spread = p.max(axis=0) - p.min(axis=0)
        scale = max(float(spread.max()), 1e-12)
        axes = tuple(int(i) for i in np.flatnonzero(spread > 1e-9 * scale))
        return axes if len(axes) >= 2 else (0, 1, 2)

    def describe(self) -> dict[str, Any]:
        """JSON-friendly summary used in metadata and reports."""
        return {
            "source": self.source,
            "name": self.name,
            "nv": self.nv,
            "end_effector": self.end_effector,
            "locked_joints": list(self.locked_joints),
            "fingerprint": self.fingerprint,
            "joint_names": self.joint_names,
            "workspace_span": self.workspace_span,
        }


# ---------------------------------------------------------------------- helpers
def _span(value: Any) -> float | None:
    if value is None:
        return None
    v = float(value)
    if not np.isfinite(v) or v <= 0:
        raise InvalidInputError(f"workspace span must be a finite number > 0, got {value!r}")
    return v


def _read_card(urdf: Path) -> dict[str, Any]:
    """Optional JSON 'model card' next to a URDF: end_effector, q0, lock."""
    card_path = urdf.with_suffix(".json")
    if not card_path.is_file():
        return {}
    try:
        data = json.loads(card_path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise RobotLoadError(f"model card {card_path} is not valid JSON: {exc}") from None
    if not isinstance(data, dict):
        raise RobotLoadError(f"model card {card_path} must hold a JSON object")
    return data


def _build_from_urdf(path: str, package_dirs: list[str]) -> tuple[pin.Model, Any]:
    try:
        model = pin.buildModelFromUrdf(path)
    except Exception as exc:  # pinocchio raises ValueError/RuntimeError with parser text
        msg = " ".join(str(exc).split())
        raise RobotLoadError(f"could not parse URDF '{path}': {msg}") from None
    visual = None
    try:
        visual = pin.buildGeomFromUrdf(model, path, pin.GeometryType.VISUAL, package_dirs=package_dirs)
    except Exception as exc:
        msg = " ".join(str(exc).split())
        warnings.warn(
            f"loaded '{path}' without visuals: {msg}. The viewer will show no geometry.",
            RuntimeWarning,
            stacklevel=3,
        )
    return model, visual


def _load_erd(name: str) -> tuple[pin.Model, Any, NDArray[np.float64], str | None, list[str]]:
    try:
        with warnings.catch_warnings():  # its hppfcl/pinocchio deprecation notices are not the user's concern
            warnings.simplefilter("ignore", DeprecationWarning)
            from example_robot_data import robots_loader
    except ImportError:  # pragma: no cover - dependency is declared
        raise RobotLoadError("example-robot-data is not installed; pip install example-robot-data") from None
    if name not in robots_loader.ROBOTS:
        known = ", ".join(sorted(ERD_DEFAULTS))
        raise RobotLoadError(
            f"unknown robot '{name}': not a file, not a bundled model "
            f"({', '.join(bundled_models())}) and not an example-robot-data name "
            f"(arms include {known})"
        )
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)
            loader = robots_loader.loader(name)
    except Exception as exc:
        raise RobotLoadError(f"example-robot-data could not load '{name}': {exc}") from None
    wrapper = loader.robot
    pkg = [os.path.join(loader.model_path, "../..")] if loader.model_path else []
    return wrapper.model, wrapper.visual_model, np.array(wrapper.q0, dtype=float), loader.df_path, pkg


def _reject_floating(model: pin.Model, src: str) -> None:
    for j in range(1, model.njoints):
        short = model.joints[j].shortname()
        if any(k in short for k in _FLOATING):
            raise UnsupportedJointError(
                f"'{src}' has a floating base (joint '{model.names[j]}' is {short}); "
                "synergy-pin needs a fixed-base arm: remove the floating root joint"
            )


def _check_joint_types(model: pin.Model, src: str) -> None:
    for j in range(1, model.njoints):
        jm = model.joints[j]
        ok = (jm.nq == 1 and jm.nv == 1) or _is_continuous(jm)
        if not ok:
            raise UnsupportedJointError(
                f"joint '{model.names[j]}' of '{src}' is {jm.shortname()} "
                f"(nq={jm.nq}, nv={jm.nv}); only revolute, continuous and prismatic "
                "joints are supported. Lock it with locked_joints=[...] or change the URDF"
            )


def _is_continuous(jm: Any) -> bool:
    s = jm.shortname()
    return jm.nq == 2 and jm.nv == 1 and ("RUB" in s or "RevoluteUnbounded" in s)


def _angular_mask(model: pin.Model) -> NDArray[np.bool_]:
    out: list[bool] = []
    for j in range(1, model.njoints):
        s = model.joints[j].shortname()
        prismatic = s.startswith("JointModelP")
        out += [not prismatic] * model.joints[j].nv
    return np.array(out, dtype=bool)


def _make_chart(model: pin.Model) -> _Chart:
    lin_q: list[int] = []
    lin_v: list[int] = []
    cos_q: list[int] = []
    sin_q: list[int] = []
    cont_v: list[int] = []
    for j in range(1, model.njoints):
        jm = model.joints[j]
        if _is_continuous(jm):
            cos_q.append(jm.idx_q)
            sin_q.append(jm.idx_q + 1)
            cont_v.append(jm.idx_v)
        else:
            lin_q += list(range(jm.idx_q, jm.idx_q + jm.nq))
            lin_v += list(range(jm.idx_v, jm.idx_v + jm.nv))
    arr = lambda v: np.array(v, dtype=np.intp)  # noqa: E731
    return _Chart(model.nq, model.nv, arr(lin_q), arr(lin_v), arr(cos_q), arr(sin_q), arr(cont_v))


def _to_coordinates(chart: _Chart, q: NDArray[np.float64]) -> NDArray[np.float64]:
    x = np.empty(chart.nv)
    x[chart.lin_v] = q[chart.lin_q]
    x[chart.cont_v] = np.arctan2(q[chart.sin_q], q[chart.cos_q])
    return x


def _limits(model: pin.Model, chart: _Chart) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    lo = np.full(chart.nv, -np.inf)
    hi = np.full(chart.nv, np.inf)
    lo[chart.lin_v] = np.asarray(model.lowerPositionLimit)[chart.lin_q]
    hi[chart.lin_v] = np.asarray(model.upperPositionLimit)[chart.lin_q]
    # A URDF revolute joint without a <limit lower/upper> parses as [0, 0]: unbounded.
    missing = lo >= hi
    lo[missing] = -np.inf
    hi[missing] = np.inf
    return lo, hi


def _lock_joints(
    model: pin.Model, visual: Any, names: list[str], q_ref: NDArray[np.float64], src: str
) -> tuple[pin.Model, Any, NDArray[np.float64]]:
    ids = []
    for n in names:
        if not model.existJointName(n):
            movable = [model.names[j] for j in range(1, model.njoints)]
            raise RobotLoadError(
                f"cannot lock joint '{n}': '{src}' has no such joint; joints are: {', '.join(movable)}"
            )
        ids.append(model.getJointId(n))
    keep = [j for j in range(1, model.njoints) if j not in ids]
    q_keep = np.concatenate([q_ref[model.joints[j].idx_q : model.joints[j].idx_q + model.joints[j].nq] for j in keep]) if keep else np.zeros(0)
    if visual is not None:
        reduced, reduced_visual = pin.buildReducedModel(model, visual, ids, q_ref)
    else:
        reduced, reduced_visual = pin.buildReducedModel(model, ids, q_ref), None
    return reduced, reduced_visual, q_keep


def _frame_index(model: pin.Model, name: str) -> int:
    """Index of frame ``name``, preferring a body/operational frame when a fixed joint shares the name.

    (``model.getFrameId`` raises on such duplicates and silently returns
    ``nframes`` for unknown names.)
    """
    matches = [i for i, f in enumerate(model.frames) if f.name == name]
    if not matches:
        raise RobotLoadError(f"frame '{name}' is not in the model")
    rank = {pin.FrameType.BODY: 0, pin.FrameType.OP_FRAME: 1, pin.FrameType.FIXED_JOINT: 2}
    return min(matches, key=lambda i: rank.get(model.frames[i].type, 3))


def _default_end_effector(model: pin.Model) -> str:
    last_joint = model.njoints - 1
    for f in reversed(list(model.frames)):
        if f.parentJoint == last_joint and f.type in (pin.FrameType.BODY, pin.FrameType.OP_FRAME):
            return str(f.name)
    return str(model.frames[model.nframes - 1].name)


def dynamics_fingerprint(model: pin.Model) -> str:
    """SHA-256 (first 16 hex digits) of the model's dynamic parameters.

    Covers joint types, the tree (parents), joint placements, inertias, limits,
    damping and gravity, each rounded to 10 decimals so the hash is stable across
    platforms. Names and visuals are left out: they do not change ``D``.
    """

    def r(a: Any) -> list[float]:
        return (np.round(np.asarray(a, dtype=float), 10) + 0.0).ravel().tolist()

    doc: dict[str, Any] = {"joints": [], "gravity": r(model.gravity.linear)}
    for j in range(1, model.njoints):
        inertia = model.inertias[j]
        doc["joints"].append(
            {
                "type": model.joints[j].shortname(),
                "parent": int(model.parents[j]),
                "placement": r(model.jointPlacements[j].homogeneous),
                "mass": r(inertia.mass),
                "lever": r(inertia.lever),
                "inertia": r(inertia.inertia),
            }
        )
    doc["lower"] = r(model.lowerPositionLimit)
    doc["upper"] = r(model.upperPositionLimit)
    doc["damping"] = r(model.damping)
    doc["armature"] = r(model.armature)
    blob = json.dumps(doc, sort_keys=True, separators=(",", ":")).encode()
    return hashlib.sha256(blob).hexdigest()[:16]
