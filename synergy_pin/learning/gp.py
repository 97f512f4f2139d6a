"""The Gaussian-process part of a learned map: its kernel, its fit, and what the fit says about its bounds.

scikit-learn's ``GaussianProcessRegressor`` with an anisotropic RBF kernel and a
white-noise term, hyperparameters by maximum marginal likelihood (deterministic:
one L-BFGS run, no restarts). The amplitude may go up to 1e4 (a variance, in the
residuals' scale; a cap at 1e2 once stopped the fit, with a worse map). The noise
level's lower bound (1e-10) is a jitter: the simulated body is noise-free, so the
fit may rest there, and that is not reported as an edge. Together the two bound the
kernel matrix's conditioning near 1e14, about what its Cholesky factor takes in
double precision (a cap of 1e6 failed to factor): a fit with the noise at its floor
and the amplitude at its cap is the noise-free interpolant within that
conditioning, and is not reported either. On the paper's arm, in the path
coordinates, the fit rests there (tests/test_future_work.py).
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["regressor", "kernel", "bound_notes", "fit_gp", "HYPER_NAMES"]


#: Line-search steps L-BFGS-B may take per iteration (SciPy's default: 20). On the flat likelihood at the
#: amplitude cap and the noise floor, 20 were sometimes too few, and whether they were came down to
#: round-off in the trials (a last-digit change of D decided it): the fit then stopped early.
MAX_LINE_SEARCH = 100


def _lbfgs(obj_func: Any, initial_theta: NDArray[np.float64], bounds: Any) -> tuple[NDArray[np.float64], float]:
    """scikit-learn's ``"fmin_l_bfgs_b"`` optimiser (SciPy's L-BFGS-B on the log-marginal likelihood and its
    gradient), with :data:`MAX_LINE_SEARCH`; a stop other than convergence warns as scikit-learn's does."""
    from scipy.optimize import minimize
    from sklearn.exceptions import ConvergenceWarning

    res = minimize(obj_func, initial_theta, method="L-BFGS-B", jac=True, bounds=bounds,
                   options={"maxls": MAX_LINE_SEARCH})
    if res.status != 0:
        warnings.warn(f"lbfgs failed to converge after {res.nit} iteration(s) (status={res.status}): {res.message}",
                      ConvergenceWarning, stacklevel=2)
    return res.x, float(res.fun)


def regressor(kern: Any, optimize: bool) -> Any:
    """A regressor with kernel ``kern``; ``optimize=False``: fitted with the kernel's hyperparameters as they are."""
    from sklearn.gaussian_process import GaussianProcessRegressor

    return GaussianProcessRegressor(kernel=kern, optimizer=_lbfgs if optimize else None,
                                    normalize_y=False, n_restarts_optimizer=0, copy_X_train=True)


def kernel(P: int) -> Any:
    """amplitude × RBF(one length scale per path coordinate, P of them) + white noise, with their ranges."""
    from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel

    return (ConstantKernel(1.0, (1e-4, 1e4)) * RBF(np.ones(P), (1e-2, 1e3))
            + WhiteKernel(1e-4, (1e-10, 1e0)))


#: The white-noise level's name: at its lower bound it is the jitter that keeps the kernel matrix factorable.
NOISE = "k2__noise_level"
AMPLITUDE = "k1__k1__constant_value"
#: Plain names of the kernel's hyperparameters (:func:`kernel`), for messages.
HYPER_NAMES = {"k1__k1__constant_value": "amplitude", "k1__k2__length_scale": "length scale",
               "k2__noise_level": "noise level"}


def bound_notes(kern: Any) -> list[str]:
    """The fitted hyperparameters of ``kern`` that sit on a bound of their range, in words.

    The same test as scikit-learn's ConvergenceWarning (``np.isclose`` of the log-hyperparameter and
    its log-bound), e.g. ``"length scale of path coordinate 2 at its lower bound 0.01"``.
    """
    theta, bounds = np.asarray(kern.theta), np.asarray(kern.bounds)
    names = [hp.name for hp in kern.hyperparameters if not hp.fixed for _ in range(hp.n_elements)]
    floor = NOISE in names and bool(np.isclose(theta[names.index(NOISE)], bounds[names.index(NOISE), 0]))
    notes: list[str] = []
    i = 0
    for hp in kern.hyperparameters:
        if hp.fixed:
            continue
        for j in range(hp.n_elements):
            name = HYPER_NAMES.get(hp.name, hp.name)
            if hp.n_elements > 1:
                name += f" of path coordinate {j + 1}"
            for side, b in (("lower", bounds[i, 0]), ("upper", bounds[i, 1])):
                if hp.name == NOISE and side == "lower":
                    continue  # a simulated body is noise-free: the floor is the kernel's jitter, not a limit of the fit
                if hp.name == AMPLITUDE and side == "upper" and floor:
                    continue  # with the noise at its floor, the cap bounds the conditioning (see the module docstring)
                if np.isclose(theta[i], b):
                    notes.append(f"{name} at its {side} bound {np.exp(b):.3g}")
            i += 1
    return notes


def fit_gp(P: int, X: NDArray[np.float64], Y: NDArray[np.float64],
           start: NDArray[np.float64] | None = None) -> tuple[Any, list[str]]:
    """Fit the GP part by maximum marginal likelihood: the regressor and :func:`bound_notes` of its kernel.

    ``start``: log-hyperparameters to start the optimiser from (the previous round's, while learning), inside
    the kernel's bounds; default: the kernel's own initial values.

    scikit-learn's ConvergenceWarning (a hyperparameter on a bound, or the optimiser stopping early) is
    not let through as it is: it would come once per refit, in scikit-learn's terms. What it says is
    returned as notes instead, recorded with the map, and :func:`~synergy_pin.learning.learn_map` turns the
    final map's notes into one :class:`~synergy_pin.exceptions.SynergyPinWarning`.
    """
    from sklearn.exceptions import ConvergenceWarning

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", ConvergenceWarning)
        kern = kernel(P)
        if start is not None and np.shape(start) == np.shape(kern.theta):
            b = np.asarray(kern.bounds)
            kern = kern.clone_with_theta(np.clip(np.asarray(start, dtype=float), b[:, 0], b[:, 1]))
        gp = regressor(kern, optimize=True).fit(X, Y)
    notes = bound_notes(gp.kernel_)
    for w in caught:
        if not issubclass(w.category, ConvergenceWarning):  # not ours to judge: pass it on unchanged
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
        elif "bound" not in str(w.message) and "the optimiser of the kernel's hyperparameters stopped early" not in notes:
            notes.append("the optimiser of the kernel's hyperparameters stopped early")
    return gp, notes
