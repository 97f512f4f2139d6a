"""The engine behind :func:`synergy_pin.simulate`'s RK4: Pinocchio's ``abaInParallel`` or compiled C.

Engines
-------
- ``"pinocchio"``: the RK4 loop of :mod:`synergy_pin.dynamics`, 4
  ``abaInParallel`` calls per step over all signals. Needs nothing beyond the
  default install; the paper's reproduction always uses it (bit-identical
  numbers, see :func:`pinned`).
- ``"compiled"``: the whole RK4 step (4 ABA stages, damping, the update)
  generated as C by CasADi from the robot's Pinocchio model
  (:mod:`.symbolic`, :mod:`.codegen`), compiled once per robot with the
  machine's C compiler, cached on disk, and run over all signals without
  Python in the loop (:mod:`.engine`). Agrees with ``"pinocchio"`` to
  round-off (~1e-14 relative), not bit for bit. Needs CasADi
  (``pip install 'synergy-pin[fast]'``) and a C compiler.
- ``"auto"`` (default): ``"compiled"`` where CasADi is installed, else
  ``"pinocchio"``.

The same choice also gives the operator D (:func:`rnea_runner`: the
library's generated RNEA plus damping, behind
:func:`synergy_pin.dynamics.inverse_dynamics`), the hand's kinematics
(:func:`hand_runner`, :mod:`.hand`) and the forward dynamics' Jacobians
(:func:`derivatives_runner`, :mod:`.derivatives`: refinement's sensitivities
and the feedback's linearisation) to the compiled code, and refinement's
variational equations on knots (:func:`variational_runner`,
:mod:`.variational`); under ``"pinocchio"`` all of them stay Pinocchio's and
numpy's.

The choice, first that is set: ``simulate(..., engine=)``; :func:`pinned`
(the paper's reproduction); ``Robot.engine``; ``$SYNERGY_PIN_ENGINE``;
``"auto"``. It depends on the settings and what is installed, never on
whether a library is in the cache, so the same command gives the same bits.

Where the compiled engine cannot be had (no compiler, an unsupported joint,
an arm too large to compile in reasonable time, a library that disagrees
with Pinocchio's ABA), simulation falls back to ``"pinocchio"`` with a
one-line :class:`~synergy_pin.exceptions.SynergyPinWarning`, once per robot
and reason. Under ``"auto"`` without CasADi there is no notice: that is the
default install. The exponential integrator (stiff damping) is always
Pinocchio's.
"""

from __future__ import annotations

import functools
import importlib.util
import os
import sys
import threading
import warnings
import weakref
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np
from numpy.typing import NDArray

from ..exceptions import InvalidInputError, SynergyPinWarning
from ..robot.description import ENGINES

if TYPE_CHECKING:
    from ..robot import Robot
    from .codegen import Library
    from .derivatives import DerivativeLibrary
    from .hand import HandLibrary
    from .variational import VariationalLibrary

__all__ = ["ENGINES", "ENV_VAR", "requested_engine", "rk4_runner", "rnea_runner", "hand_runner", "derivatives_runner",
           "variational_runner", "pinned",
           "pinocchio_engine", "engine_status", "casadi_installed"]

ENV_VAR = "SYNERGY_PIN_ENGINE"

#: Largest relative difference accepted between the compiled ABA and ``pin.aba`` at the self-check.
SELF_CHECK_RTOL = 1e-9

Rollout = Callable[..., tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]]
F = TypeVar("F", bound=Callable[..., Any])
L = TypeVar("L")

_PINNED: list[str] = []
_LOCK = threading.RLock()


@functools.lru_cache(maxsize=1)
def casadi_installed() -> bool:
    """True when CasADi can be imported (checked once, without importing it)."""
    return importlib.util.find_spec("casadi") is not None


def _check(name: str, where: str) -> str:
    if name not in ENGINES:
        raise InvalidInputError(f"{where} is {name!r}, not an engine; choose one of {', '.join(ENGINES)}")
    return name


def requested_engine(engine: str | None = None, robot: "Robot | None" = None) -> str:
    """The engine asked for (``"auto"``, ``"compiled"`` or ``"pinocchio"``), by the order of the module docstring."""
    if engine is not None:
        return _check(engine, "engine")
    if _PINNED:
        return _PINNED[-1]
    if robot is not None and getattr(robot, "engine", None) is not None:
        return _check(str(robot.engine), "Robot.engine")
    env = os.environ.get(ENV_VAR, "").strip().lower()
    return _check(env, f"${ENV_VAR}") if env else "auto"


@contextmanager
def pinned(engine: str) -> Iterator[None]:
    """Use ``engine`` for every simulation in the block, whatever the robot or environment says.

    Also sets ``$SYNERGY_PIN_ENGINE`` for the block, so worker processes
    started inside it (a study's Dask cluster) use the same engine.
    """
    _check(engine, "engine")
    with _LOCK:
        _PINNED.append(engine)
        old = os.environ.get(ENV_VAR)
        os.environ[ENV_VAR] = engine
    try:
        yield
    finally:
        with _LOCK:
            _PINNED.pop()
            if old is None:
                os.environ.pop(ENV_VAR, None)
            else:
                os.environ[ENV_VAR] = old


def pinocchio_engine(fn: F) -> F:
    """Decorator: ``fn`` runs with :func:`pinned` ``("pinocchio")`` (the paper's numbers stay bit-identical)."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        with pinned("pinocchio"):
            return fn(*args, **kwargs)

    return wrapper  # type: ignore[return-value]


@dataclass
class _State:
    """What the compiled route gave for one robot: a library, or why there is none."""

    lib: "Library | None"
    reason: str = ""


_STATES: "weakref.WeakKeyDictionary[Robot, _State]" = weakref.WeakKeyDictionary()
_LIBS: dict[str, "Library"] = {}  # by cache key: robots with the same dynamics share one loaded library
_NOTICED: set[tuple[str, str]] = set()


def _disagreement(what: str, pairs: list[tuple[NDArray[np.float64], NDArray[np.float64]]]) -> str:
    """"" if every compiled result matches Pinocchio's reference to :data:`SELF_CHECK_RTOL` (relative to
    1 + its magnitude, where finite), else what differs; ``pairs``: (compiled, reference) arrays."""
    worst = 0.0
    for got, ref in pairs:
        finite = np.isfinite(ref)
        if not np.array_equal(finite, np.isfinite(got)):  # a model both engines break on (massless links) agrees
            return f"its compiled {what} is not finite where Pinocchio's is, or the other way round"
        if finite.any():
            err = float(np.max(np.abs(got[finite] - ref[finite]))) / (1.0 + float(np.max(np.abs(ref[finite]))))
            worst = max(worst, err)
    return "" if worst <= SELF_CHECK_RTOL else f"its compiled {what} differs from Pinocchio's by {worst:.1e} (relative)"


def _self_check(robot: "Robot", lib: "Library") -> str:
    """"" if the library's ABA and RNEA match ``pin.aba`` and ``pin.rnea`` at a few fixed states, else what differs."""
    import pinocchio as pin

    from .engine import aba, rnea

    data = robot.model.createData()
    rng = np.random.default_rng(12345)  # a fixed test pattern, not a result: no user seed needed
    lo, hi = robot.finite_limits()
    pairs = []
    for _ in range(3):
        q = lo + (hi - lo) * rng.random(robot.nv)
        v = rng.uniform(-1.0, 1.0, robot.nv)
        tau = rng.uniform(-1.0, 1.0, robot.nv) * (1.0 + np.abs(robot.damping))
        ref = pin.aba(robot.model, data, robot.to_pinocchio(q), v, tau - robot.damping * v)
        pairs.append((aba(lib, q, v, tau), ref))
    why = _disagreement("ABA", pairs)
    if why:
        return why
    q = lo + (hi - lo) * rng.random((3, robot.nv))
    v, acc = rng.uniform(-1.0, 1.0, (2, 3, robot.nv))
    got = rnea(lib, q, v, acc)
    return _disagreement("RNEA", [(got[k], pin.rnea(robot.model, data, robot.to_pinocchio(q[k]), v[k], acc[k])
                                   + robot.damping * v[k]) for k in range(3)])


def _why_not(exc: Exception) -> str:
    """What to tell the user when a compiled library could not be had (Pinocchio's route is then used)."""
    from . import codegen
    from .model import UnsupportedModel

    if isinstance(exc, UnsupportedModel):
        return f"the compiled route does not support it: {exc}"
    if isinstance(exc, codegen.CompileError):
        return str(exc)
    return f"{type(exc).__name__}: {exc}"  # CasADi or the loader failing in a way not foreseen


def _kept(libs: dict[str, L], key: str, build: Callable[[], L], check: Callable[[L], str],
          notice: tuple[str, str] | None = None) -> tuple[L | None, str]:
    """The library of cache ``key``: the one this process loaded already (``libs``), else ``build()``, kept
    when ``check(lib)`` finds no disagreement with Pinocchio; ``(None, why)`` when it does. ``notice``:
    ``(cache name, message)``, printed on a terminal before a build that is not in the disk cache yet."""
    from . import codegen

    lib = libs.get(key)
    if lib is None:
        if notice is not None and sys.stderr.isatty() and not codegen.is_cached(notice[0], key):
            print(notice[1], file=sys.stderr, flush=True)
        lib = build()
        why = check(lib)
        if why:
            return None, why
        libs[key] = lib
    return lib, ""


def _build(robot: "Robot") -> _State:
    from . import codegen
    from .model import joint_specs

    if not casadi_installed():
        return _State(None, "CasADi is not installed (pip install 'synergy-pin[fast]')")
    try:
        specs = joint_specs(robot.model)
        gravity = np.array(robot.model.gravity.linear, dtype=float)
        opts = codegen.BuildOptions.from_env()
        key = codegen.model_key(specs, gravity, opts)
        kept = _kept(_LIBS, key, lambda: codegen.build(specs, gravity, opts, name=robot.source),
                     lambda lib: _self_check(robot, lib),
                     (robot.source, f"synergy-pin: compiling the RK4 step of {robot.source} ({robot.nv} joints; "
                                    f"once, cached in {codegen.cache_dir()})"))
    except Exception as exc:  # say why, keep simulating with Pinocchio
        return _State(None, _why_not(exc))
    return _State(*kept)


def _state(robot: "Robot") -> _State:
    with _LOCK:
        st = _STATES.get(robot)
        if st is None:
            st = _STATES[robot] = _build(robot)
        return st


def rk4_runner(robot: "Robot", engine: str | None = None) -> Rollout | None:
    """The compiled rollout for ``robot`` (:func:`.engine.rk4_rollout` bound to its library), or ``None``.

    ``None`` means: integrate with Pinocchio's engine (asked for, or the
    compiled one unavailable; a notice then says why, see the module docstring).
    """
    name = requested_engine(engine, robot)
    if name == "pinocchio" or (name == "auto" and not casadi_installed()):
        return None
    st = _state(robot)
    if st.lib is None:
        with _LOCK:
            seen = (robot.source, st.reason) in _NOTICED
            _NOTICED.add((robot.source, st.reason))
        if not seen:
            warnings.warn(f"the compiled RK4 engine is unavailable for '{robot.source}' ({st.reason}); simulating "
                          f"with Pinocchio's abaInParallel instead (set {ENV_VAR}=pinocchio to silence this)",
                          SynergyPinWarning, stacklevel=3)
        return None
    from .engine import rk4_rollout

    return functools.partial(rk4_rollout, st.lib, n_threads=robot.n_threads)


def rnea_runner(robot: "Robot") -> "Callable[..., NDArray[np.float64]] | None":
    """The compiled operator D for ``robot`` (:func:`.engine.rnea` bound to its library and threads), or ``None``:
    use Pinocchio's ``rneaInParallel``. Chosen as the RK4 engine is (:func:`requested_engine`; the paper's
    reproduction pins Pinocchio); where the compiled engine is unavailable, :func:`rk4_runner`'s notice says why."""
    name = requested_engine(None, robot)
    if name == "pinocchio" or not casadi_installed():
        return None
    st = _state(robot)
    if st.lib is None:
        return None
    from .engine import rnea

    return functools.partial(rnea, st.lib, n_threads=robot.n_threads)


def engine_status(robot: "Robot", engine: str | None = None) -> dict[str, Any]:
    """What :func:`synergy_pin.simulate` would use for ``robot``'s RK4: ``{"requested", "used", "reason", "library"}``."""
    name = requested_engine(engine, robot)
    if name == "pinocchio" or (name == "auto" and not casadi_installed()):
        return {"requested": name, "used": "pinocchio", "reason": "" if name == "pinocchio" else
                "CasADi is not installed", "library": None, "compile_seconds": None}
    st = _state(robot)
    return {"requested": name, "used": "compiled" if st.lib else "pinocchio", "reason": st.reason,
            "library": str(st.lib.path) if st.lib else None,
            "compile_seconds": st.lib.compile_seconds if st.lib else None}


# ---------------------------------------------------------------------- the hand's kinematics
_HAND_STATES: "weakref.WeakKeyDictionary[Robot, tuple[HandLibrary | None, str]]" = weakref.WeakKeyDictionary()
_HAND_LIBS: dict[str, "HandLibrary"] = {}  # by cache key


def _build_hand(robot: "Robot") -> "tuple[HandLibrary | None, str]":
    from . import codegen
    from .hand import build_hand, hand_key, hand_spec, self_check
    from .model import joint_specs

    try:
        specs = joint_specs(robot.model)
        hand = hand_spec(robot.model, robot.ee_frame_id)
        opts = codegen.BuildOptions.from_env()
        key = hand_key(specs, hand, opts)
        return _kept(_HAND_LIBS, key, lambda: build_hand(specs, hand, opts, name=robot.source),
                     lambda lib: self_check(robot, lib))
    except Exception as exc:  # keep Pinocchio's kinematics
        return None, _why_not(exc)


def hand_runner(robot: "Robot", engine: str | None = None) -> "HandLibrary | None":
    """The compiled hand kinematics of ``robot`` (:class:`.hand.HandLibrary`), or ``None``: use Pinocchio's.

    Chosen as the RK4 engine is (:func:`requested_engine`): ``"pinocchio"`` (and
    so :func:`pinned`, the paper's reproduction) keeps Pinocchio's kinematics,
    bit for bit; ``"auto"`` takes the compiled one where CasADi is installed and
    the arm is supported. Where it cannot be had, the RK4 engine's own notice
    (:func:`rk4_runner`) has told the user already, so this one stays silent.
    """
    name = requested_engine(engine, robot)
    if name == "pinocchio" or not casadi_installed():
        return None
    with _LOCK:
        st = _HAND_STATES.get(robot)
        if st is None:
            st = _HAND_STATES[robot] = _build_hand(robot)
    return st[0]


# ---------------------------------------------------------------------- the dynamics' derivatives
_DER_STATES: "weakref.WeakKeyDictionary[Robot, DerivativeLibrary | None]" = weakref.WeakKeyDictionary()
_DER_LIBS: dict[str, "DerivativeLibrary"] = {}  # by cache key


def _build_derivatives(robot: "Robot") -> "DerivativeLibrary | None":
    from . import codegen
    from .derivatives import build_derivatives, derivatives_key, reference_pairs
    from .model import joint_specs

    try:
        specs = joint_specs(robot.model)
        gravity = np.array(robot.model.gravity.linear, dtype=float)
        opts = codegen.BuildOptions.from_env()
        key = derivatives_key(specs, gravity, opts)
        kept = _kept(_DER_LIBS, key, lambda: build_derivatives(specs, gravity, opts, name=robot.source),
                     lambda lib: _disagreement("dynamics derivatives", reference_pairs(robot, lib)),
                     (f"{robot.source}-derivatives",
                      f"synergy-pin: compiling the dynamics' derivatives of {robot.source} for refinement "
                      f"({robot.nv} joints; once, a few seconds, cached in {codegen.cache_dir()})"))
        return kept[0]
    except Exception:  # an arm too large, no compiler, or a failure not foreseen: keep Pinocchio's derivatives
        return None


def derivatives_runner(robot: "Robot") -> "DerivativeLibrary | None":
    """The compiled Jacobians of ``robot``'s forward dynamics (:class:`.derivatives.DerivativeLibrary`), or
    ``None``: use ``pin.computeABADerivatives``.

    Chosen as the RK4 engine is (:func:`requested_engine`; the paper's reproduction pins Pinocchio), and
    only where the compiled RK4 engine itself is available: where it is not, :func:`rk4_runner`'s notice
    has said why, so this one stays silent (as it does for an arm whose derivatives are too large to be
    worth compiling, or a library that disagrees with Pinocchio: Pinocchio's derivatives are then used).
    """
    name = requested_engine(None, robot)
    if name == "pinocchio" or not casadi_installed() or _state(robot).lib is None:
        return None
    with _LOCK:
        if robot not in _DER_STATES:
            _DER_STATES[robot] = _build_derivatives(robot)
        return _DER_STATES[robot]


# ---------------------------------------------------------------------- the variational equations' kernels
_VARIATIONAL: list["VariationalLibrary | None"] = []  # built once per process: the kernels know no robot


def variational_runner(robot: "Robot") -> "VariationalLibrary | None":
    """The compiled kernels of refinement's linear model (:class:`.variational.VariationalLibrary`), or ``None``:
    use their numpy form. Chosen as the RK4 engine is (:func:`requested_engine`): ``"pinocchio"`` keeps numpy;
    otherwise they need only a C compiler (no CasADi), and without one numpy is used, silently (the RK4
    engine's notice says what is missing)."""
    if requested_engine(None, robot) == "pinocchio" or not casadi_installed():
        return None
    with _LOCK:
        if not _VARIATIONAL:
            from . import codegen
            from .variational import build_variational

            try:
                _VARIATIONAL.append(build_variational(codegen.BuildOptions.from_env()))
            except (codegen.CompileError, OSError):
                _VARIATIONAL.append(None)
        return _VARIATIONAL[0]
