"""Fits of E_r(v) and Δt(v): polynomial least squares, order by leave-one-out, t-bounds.

Order selection. Orders 0..`max_degree` are tried, but only those leaving at least
`min_residual_dof` residual degrees of freedom (n >= order + 1 + min_residual_dof; with the
paper's n = 4 and the default 2, that is a line at most). Among them the order with the
smallest leave-one-out error (mean |e_i / (1 − h_ii)|, from the hat matrix) wins, except that
the lowest order within 5 % of that error is preferred (parsimony). The paper recommends a
material-specific constant for Δt, our default.

Quality. R² = 1 − SS_res/SS_tot and the mean
absolute error MAE are reported, with the leave-one-out MAE. R² is None for a constant
(it explains no variation by construction) or when every y is equal.

Prediction bounds for small n. For a new trial at speed v the one-sided bound at level c is
    ŷ(v) ± t_{c, n−p} · s · sqrt(1 + x(v)ᵀ (XᵀX)⁻¹ x(v)),
s² = SS_res/(n − p), p = order + 1, t the Student quantile (wide for n = 4: t_{0.95,3} = 2.35).

Conservative option. F_avg = m·v·(1 + sqrt(E_r))/Δt grows with E_r and shrinks with Δt, so
the safe sides are the UPPER bound of E_r and the LOWER bound of Δt (and the upper bound of
the peak-to-average ratio). The bound is not a polynomial (it has the square root), so the
stored polynomial is the same-order least-squares fit of the bound on 33 speeds over the valid
range, shifted by its largest shortfall so that it lies on the safe side of the bound at
every one of them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.stats import t as student_t

from profiles.trials.errors import FitError

GRID = 33
PARSIMONY = 0.05  # a higher order must cut the leave-one-out error by more than 5 %


def _design(x: np.ndarray, degree: int) -> np.ndarray:
    return np.vander(np.asarray(x, dtype=np.float64), degree + 1, increasing=True)


@dataclass(frozen=True)
class PolyFit:
    coeffs: tuple[float, ...]  # ascending powers of v
    degree: int
    x: np.ndarray
    y: np.ndarray
    r2: float | None
    mae: float
    loo_mae: float | None
    residual_sd: float | None  # None when n == p
    xtx_inv: np.ndarray

    @property
    def n(self) -> int:
        return int(self.x.size)

    @property
    def dof(self) -> int:
        return self.n - (self.degree + 1)

    def predict(self, v: np.ndarray | float) -> np.ndarray:
        return _design(np.atleast_1d(v), self.degree) @ np.asarray(self.coeffs)

    def bound(self, v: np.ndarray | float, side: int, confidence: float) -> np.ndarray:
        """One-sided prediction bound for a new trial: side +1 upper, −1 lower."""
        if self.residual_sd is None or self.dof < 1:
            raise FitError(
                f"a prediction bound needs more trials than parameters: n = {self.n}, "
                f"order {self.degree}"
            )
        xd = _design(np.atleast_1d(v), self.degree)
        lev = np.einsum("ij,jk,ik->i", xd, self.xtx_inv, xd)
        tq = float(student_t.ppf(confidence, self.dof))
        return self.predict(v) + side * tq * self.residual_sd * np.sqrt(1.0 + lev)


def fit_degree(x: np.ndarray, y: np.ndarray, degree: int) -> PolyFit:
    xd = _design(x, degree)
    coeffs, *_ = np.linalg.lstsq(xd, y, rcond=None)
    xtx_inv = np.linalg.pinv(xd.T @ xd)
    resid = y - xd @ coeffs
    ss_res = float(resid @ resid)
    ss_tot = float(np.sum((y - y.mean()) ** 2))
    flat = degree == 0 or ss_tot <= 1e-30 * max(1.0, float(y @ y))
    r2 = None if flat else 1.0 - ss_res / ss_tot
    dof = x.size - (degree + 1)
    hat = np.einsum("ij,jk,ik->i", xd, xtx_inv, xd)
    loo = None
    if dof >= 1 and np.all(hat < 1.0 - 1e-9):
        loo = float(np.mean(np.abs(resid / (1.0 - hat))))
    return PolyFit(
        coeffs=tuple(float(c) for c in coeffs),
        degree=degree,
        x=np.asarray(x, dtype=np.float64),
        y=np.asarray(y, dtype=np.float64),
        r2=r2,
        mae=float(np.mean(np.abs(resid))),
        loo_mae=loo,
        residual_sd=(ss_res / dof) ** 0.5 if dof >= 1 else None,
        xtx_inv=xtx_inv,
    )


def select_fit(x: np.ndarray, y: np.ndarray, max_degree: int, min_residual_dof: int) -> PolyFit:
    """The order with the least leave-one-out error among those the small-n guard allows."""
    if x.size == 0:
        raise FitError("no trials to fit")
    allowed = [d for d in range(max_degree + 1) if x.size >= d + 1 + min_residual_dof]
    if len(np.unique(x)) < 2:
        allowed = [0]
    fits = [fit_degree(x, y, d) for d in allowed or [0]]
    best = min(f.loo_mae if f.loo_mae is not None else np.inf for f in fits)
    # Parsimony: the lowest order within PARSIMONY of the best leave-one-out error.
    return next(
        f
        for f in fits
        if (f.loo_mae if f.loo_mae is not None else np.inf) <= best * (1.0 + PARSIMONY)
    )


def valid_range(x: np.ndarray, margin: float) -> tuple[float, float]:
    """The trials' speed range [min, max], widened by `margin` on each side, never below 0.
    A fit is trusted only where trials were run; with all trials at one speed the range is a
    point, and only a stated margin can make it an interval."""
    lo, hi = float(x.min()) - margin, float(x.max()) + margin
    if not hi > lo:
        raise FitError(
            f"every trial is at {float(x.min()):.4f} m/s: a fit's valid range needs trials at "
            "two speeds, or a stated margin (--range-margin-mps)"
        )
    return max(lo, 0.0), hi


def conservative_coeffs(
    fit: PolyFit, side: int, confidence: float, speed_range: tuple[float, float]
) -> tuple[float, ...]:
    """Coefficients of a polynomial on the safe `side` of the prediction bound on the range."""
    grid = np.linspace(speed_range[0], speed_range[1], GRID)
    target = fit.bound(grid, side, confidence)
    c, *_ = np.linalg.lstsq(_design(grid, fit.degree), target, rcond=None)
    c = np.asarray(c, dtype=np.float64)
    shortfall = side * (target - _design(grid, fit.degree) @ c)
    c[0] += side * max(float(shortfall.max()), 0.0)
    return tuple(float(v) for v in c)
