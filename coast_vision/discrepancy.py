"""The model-discrepancy workflow: where model and measurement disagree, and what is missing.

:func:`diagnose` runs the seed's hand loop (Eq. 1 missed friction; friction factors were added
and tuned; a low-stroke non-linearity stayed unexplained) as a tool:

1. Residuals ``kappa_measured - kappa_model`` of the base model (seed-eq1: Eq. (1) with eta = 1,
   mu_inn = mu_poly = 0, kappa_pc = 0; seed-eq4: the packaged Eq. (4) values; or any
   :class:`~coast_vision.model.ModelParams`). The model curvature is the inverse of the stroke
   model at the commanded stroke.
2. Where they disagree: residual structure against X_t, X_b, X_d and direction, with 95 %
   confidence intervals, as sentences (:func:`where_they_disagree`).
3. Each candidate of :mod:`coast_vision.effects` not yet in the model is fitted
   (``scipy.optimize.least_squares``, bounded) together with the effects already added and the
   base's free parameters, and scored by cross-validation that holds out whole sweeps (a sweep =
   one (X_d, X_b, trial, direction) run) and by BIC.
4. Greedy forward selection with a noise-tied threshold: the best candidate is added only if its
   CV RMSE beats the current model's by more than ``k_noise * noise / sqrt(n)`` **and** its BIC
   is lower by more than ``min_bic_drop`` (10: "very strong" evidence). Candidates whose CV RMSE
   is within ``k_confound * noise / sqrt(n)`` of the best are near-equal; of those the one with
   the lowest BIC (fewest parameters for the same fit) is added. Repeat until none passes.
5. Confounds: (a) near-equal candidates that would also pass the threshold at the same step are
   reported as confounded with the one added; (b) after the last step, a candidate not added
   whose sensitivity columns (d kappa / d parameter at its neutral value) lie in the span of the
   final model's columns (R^2 >= ``confound_r2``) is reported as absorbed by the added effect
   that explains most of it. Each report names a measurement that would separate the pair.
6. A report (:class:`DiscrepancyReport`): effects in the order added, their parameters with
   standard errors (from the Jacobian, ``s^2 (J^T J)^-1``), RMSE overall and per (X_d, X_b)
   group before and after each step (the seed's Table II), and the curves for the figures of
   :mod:`coast_vision.plots.discrepancy`.

Noise level, in priority: the caller's ``noise_per_m`` (a value the user gives always wins, as
``--mm-per-px`` does for pixel spacing), replicate trials (pooled within-replicate SD at equal
commanded points), a ``kappa_std_per_m`` column (RMS), the scatter within sweeps (a robust
local-linear residual: each point against the line through its neighbours).

The model curvature is computed with a fast grid inverse: for each distinct operating condition
the stroke is evaluated on a curvature grid (denser at low curvature) and inverted by linear
interpolation; :class:`~coast_vision.effects.EffectModel` gives the exact (bisection) inverse
that tests compare against.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy import optimize, stats

from . import model as _model
from .effects import EFFECTS, Effect, EffectModel, OperatingPoints, direction_sign, get_effect
from .errors import DataError, ParamsError
from .model import ModelParams

__all__ = [
    "DiscrepancySettings",
    "ParamEstimate",
    "CandidateScore",
    "Step",
    "Confound",
    "GroupRMSE",
    "Curve",
    "DiscrepancyReport",
    "diagnose",
    "resolve_base",
    "estimate_noise",
    "where_they_disagree",
    "read_command_log",
    "measurements_from_frames",
    "write_report",
]

#: Free base-model keys, their fit bounds and typical sizes.
_BASE_BOUNDS: dict[str, tuple[float, float, float]] = {
    "eta": (1.0, 1.1, 0.002),
    "mu_inn": (0.0, 2.0, 0.05),
    "mu_poly": (0.0, 2.0, 0.05),
    "kappa_pc_per_m": (0.0, 50.0, 1.0),
}

#: Measurements that separate specific pairs (frozenset of names -> sentence).
_SEPARATE: dict[frozenset, str] = {
    frozenset({"notch_friction", "path_friction"}): (
        "both grow with X_b on this design; measure the tendon tension at the actuator while "
        "sweeping X_b with the curved path straightened (alpha_path ~ 0), or change alpha_path "
        "at fixed X_b: only path friction follows the path"
    ),
    frozenset({"proximal_friction", "path_friction"}): (
        "both give a constant gain; measure the tension on both sides of the proximal curve, or "
        "repeat with a different curved-path angle alpha_path"
    ),
    frozenset({"notch_friction", "proximal_friction"}): (
        "sweep X_b down to short bending lengths: the notch factor is 1 at X_b = 0, a proximal "
        "gain is not"
    ),
    frozenset({"tendon_slack", "low_stroke_compliance"}): (
        "sample the stroke finely near zero: slack has a sharp corner, compliance a gradual start"
    ),
    frozenset({"tendon_slack", "hysteresis"}): (
        "sweep the stroke up and down: hysteresis changes sign with direction, slack does not"
    ),
    frozenset({"precurvature", "tendon_slack"}): (
        "image the tip at zero stroke: pre-curvature bends it, slack leaves it straight"
    ),
}


@dataclass(frozen=True)
class DiscrepancySettings:
    """Settings of :func:`diagnose` (loadable with ``settings_from_mapping``).

    Attributes
    ----------
    candidates : tuple of str
        Candidate names to try; empty = every registered effect not already in the base.
    cv_folds : int
        Folds of whole sweeps for cross-validation (at most the number of sweeps).
    k_noise : float
        Acceptance: CV RMSE improvement must exceed ``k_noise * noise / sqrt(n)`` [1/m].
    min_bic_drop : float
        Acceptance: BIC must fall by more than this.
    k_confound : float
        Near-equal CV RMSE: within ``k_confound * noise / sqrt(n)`` of the best.
    confound_r2 : float
        Absorbed candidates: R^2 of its sensitivity columns on the final model's.
    max_effects : int
        Stop after this many additions.
    n_grid : int
        Curvature grid points per operating condition for the fast inverse.
    max_nfev : int
        Function evaluations per least-squares fit.
    seed : int
        Seed of the fold assignment.
    """

    candidates: tuple[str, ...] = ()
    cv_folds: int = 8
    k_noise: float = 3.0
    min_bic_drop: float = 10.0
    k_confound: float = 1.0
    confound_r2: float = 0.99
    max_effects: int = 6
    n_grid: int = 160
    max_nfev: int = 200
    seed: int = 0

    def __post_init__(self) -> None:
        if self.cv_folds < 2:
            raise ValueError("cv_folds must be >= 2")
        if self.n_grid < 20:
            raise ValueError("n_grid must be >= 20")
        for name in self.candidates:
            get_effect(name)


@dataclass(frozen=True)
class ParamEstimate:
    """A fitted parameter: value, standard error and unit."""

    effect: str
    name: str
    value: float
    std: float
    unit: str

    def to_dict(self) -> dict[str, Any]:
        return {
            "effect": self.effect,
            "name": self.name,
            "value": self.value,
            "std": self.std,
            "unit": self.unit,
        }


@dataclass(frozen=True)
class CandidateScore:
    """One candidate's scores at one step."""

    effect: str
    rmse_per_m: float
    cv_rmse_per_m: float
    bic: float
    n_params: int
    passes: bool
    note: str = ""

    def to_dict(self) -> dict[str, Any]:
        return {
            "effect": self.effect,
            "rmse_per_m": self.rmse_per_m,
            "cv_rmse_per_m": self.cv_rmse_per_m,
            "bic": self.bic,
            "n_params": self.n_params,
            "passes": self.passes,
            "note": self.note,
        }


@dataclass(frozen=True)
class GroupRMSE:
    """RMSE per (X_d, X_b) group at each stage: before, then after each step (Table II)."""

    x_d_mm: float
    x_b_mm: float
    n: int
    rmse_per_m: tuple[float, ...]

    def to_dict(self) -> dict[str, Any]:
        return {
            "x_d_mm": self.x_d_mm,
            "x_b_mm": self.x_b_mm,
            "n": self.n,
            "rmse_per_m": list(self.rmse_per_m),
        }


@dataclass(frozen=True)
class Step:
    """One accepted addition."""

    effect: str
    rmse_per_m: float
    cv_rmse_per_m: float
    bic: float
    delta_cv_per_m: float
    delta_bic: float
    score: float
    params: tuple[ParamEstimate, ...]
    candidates: tuple[CandidateScore, ...]

    def to_dict(self) -> dict[str, Any]:
        return {
            "effect": self.effect,
            "rmse_per_m": self.rmse_per_m,
            "cv_rmse_per_m": self.cv_rmse_per_m,
            "score": self.score,
            "bic": self.bic,
            "delta_cv_per_m": self.delta_cv_per_m,
            "delta_bic": self.delta_bic,
            "params": {
                f"{p.effect}.{p.name}": {"value": p.value, "std": p.std, "unit": p.unit}
                for p in self.params
            },
            "candidates": [c.to_dict() for c in self.candidates],
        }


@dataclass(frozen=True)
class Confound:
    """Candidates these data cannot tell apart.

    ``effects`` holds two names, or, for a candidate absorbed by several added effects together,
    those effects' names followed by the candidate's.
    """

    effects: tuple[str, ...]
    reason: str
    separate_by: str

    def to_dict(self) -> dict[str, Any]:
        return {
            "effects": list(self.effects),
            "reason": self.reason,
            "separate_by": self.separate_by,
        }


@dataclass(frozen=True, eq=False)
class Curve:
    """Model curves on a stroke grid for one (X_d, X_b, direction) condition (for figures)."""

    x_d_mm: float
    x_b_mm: float
    direction: float
    x_t_mm: np.ndarray
    kappa_before_per_m: np.ndarray
    kappa_after_per_m: np.ndarray


@dataclass(frozen=True, eq=False)
class DiscrepancyReport:
    """Result of :func:`diagnose` (``to_dict`` is what ``--json`` prints).

    Arrays (``x_t_mm`` ... ``kappa_after_per_m``) are per measurement point; ``curves`` hold the
    model lines for the figures.
    """

    base: str
    base_contains: tuple[str, ...]
    free_base_params: tuple[str, ...]
    n_points: int
    n_sweeps: int
    noise_per_m: float
    noise_source: str
    rmse_before_per_m: float
    rmse_base_fitted_per_m: float
    rmse_after_per_m: float
    effects_added: tuple[str, ...]
    steps: tuple[Step, ...]
    final_params: tuple[ParamEstimate, ...]
    where: tuple[str, ...]
    where_after: tuple[str, ...]
    confounded: tuple[Confound, ...]
    not_tested: tuple[str, ...]
    groups: tuple[GroupRMSE, ...]
    threshold_cv_per_m: float
    notes: tuple[str, ...]
    x_t_mm: np.ndarray = field(repr=False)
    x_b_mm: np.ndarray = field(repr=False)
    x_d_mm: np.ndarray = field(repr=False)
    direction: np.ndarray = field(repr=False)
    kappa_per_m: np.ndarray = field(repr=False)
    kappa_before_per_m: np.ndarray = field(repr=False)
    kappa_after_per_m: np.ndarray = field(repr=False)
    curves: tuple[Curve, ...] = field(repr=False, default=())

    @property
    def stage_names(self) -> tuple[str, ...]:
        """Column names of the group table: ``before``, ``base refitted`` (when the base has free
        keys), then ``+effect`` per step."""
        head = ("before", "base refitted") if self.free_base_params else ("before",)
        return head + tuple(f"+{s.effect}" for s in self.steps)

    def to_dict(self) -> dict[str, Any]:
        return {
            "base": self.base,
            "base_contains": list(self.base_contains),
            "free_base_params": list(self.free_base_params),
            "n_points": self.n_points,
            "n_sweeps": self.n_sweeps,
            "effects_added": list(self.effects_added),
            "rmse_before_per_m": self.rmse_before_per_m,
            "rmse_base_fitted_per_m": self.rmse_base_fitted_per_m,
            "rmse_after_per_m": self.rmse_after_per_m,
            "noise_per_m": self.noise_per_m,
            "noise_source": self.noise_source,
            "threshold_cv_per_m": self.threshold_cv_per_m,
            "steps": [s.to_dict() for s in self.steps],
            "final_params": [p.to_dict() for p in self.final_params],
            "where": list(self.where),
            "where_after": list(self.where_after),
            "confounded": [c.to_dict() for c in self.confounded],
            "not_tested": list(self.not_tested),
            "notes": list(self.notes),
            "groups": {
                "stages": list(self.stage_names),
                "rows": [g.to_dict() for g in self.groups],
            },
        }


# ----------------------------------------------------------------------------------------------
# Inputs
# ----------------------------------------------------------------------------------------------


def resolve_base(base: str | ModelParams | Path | None) -> tuple[str, ModelParams]:
    """The base model: ``"seed-eq1"`` (default), ``"seed-eq4"``, a params TOML path, or ModelParams.

    Returns
    -------
    name, params : str, ModelParams

    Raises
    ------
    ParamsError
        An unknown name or a bad parameter file.
    """
    if base is None or (isinstance(base, str) and base == "seed-eq1"):
        return "seed-eq1", _model.load_params().replace(
            eta=1.0, mu_inn=0.0, mu_poly=0.0, kappa_pc_per_m=0.0
        )
    if isinstance(base, ModelParams):
        return "params", base
    if isinstance(base, str) and base == "seed-eq4":
        return "seed-eq4", _model.load_params()
    p = Path(base)
    if p.suffix.lower() != ".toml" and not p.exists():
        raise ParamsError(
            f"unknown base model {str(base)!r}: use seed-eq1, seed-eq4 or a params .toml file"
        )
    return str(p), _model.load_params(p)


@dataclass(frozen=True, eq=False)
class _Data:
    x_t: np.ndarray
    x_b: np.ndarray
    x_d: np.ndarray
    kappa: np.ndarray
    direction: np.ndarray  # sign
    has_direction: bool
    trial: np.ndarray
    kappa_std: np.ndarray | None
    sweep: np.ndarray  # sweep id per point
    n_sweeps: int

    @property
    def n(self) -> int:
        return int(self.x_t.size)


def _as_data(data: Any) -> _Data:
    try:
        x_t = np.asarray(data.x_t_mm, float).ravel()
        x_b = np.asarray(data.x_b_mm, float).ravel()
        x_d = np.asarray(data.x_d_mm, float).ravel()
        kappa = np.asarray(data.kappa_per_m, float).ravel()
    except AttributeError as exc:
        raise DataError(
            f"diagnose() needs measurements with x_t_mm, x_b_mm, x_d_mm, kappa_per_m ({exc})"
        ) from None
    n = x_t.size
    if not (x_b.size == x_d.size == kappa.size == n):
        raise DataError("measurement columns differ in length")
    if n < 8:
        raise DataError(f"only {n} measurement points; the diagnosis needs at least 8")
    bad = ~(np.isfinite(x_t) & np.isfinite(x_b) & np.isfinite(x_d) & np.isfinite(kappa))
    if bad.any():
        rows = ", ".join(str(i + 1) for i in np.flatnonzero(bad)[:8])
        raise DataError(f"non-finite values in measurement rows {rows}; drop or fix them")
    direction = getattr(data, "direction", None)
    has_dir = direction is not None
    dsign = direction_sign(direction) if has_dir else np.zeros(n)
    dsign = np.asarray(dsign, float).ravel()
    if has_dir and not (np.any(dsign > 0) and np.any(dsign < 0)):
        has_dir = False  # one direction only: a hysteresis loop cannot be seen
    trial_raw = getattr(data, "trial", None)
    trial = (
        np.zeros(n)
        if trial_raw is None
        else np.unique(np.asarray(trial_raw).astype(str), return_inverse=True)[1].astype(float)
    )
    std = getattr(data, "kappa_std_per_m", None)
    std = None if std is None else np.asarray(std, float).ravel()
    keys = np.stack([x_d, x_b, trial, dsign], axis=1)
    _, sweep = np.unique(keys, axis=0, return_inverse=True)
    sweep = sweep.ravel()
    return _Data(x_t, x_b, x_d, kappa, dsign, has_dir, trial, std, sweep, int(sweep.max()) + 1)


def _t_ci(values: np.ndarray) -> tuple[float, float, float]:
    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return math.nan, math.nan, math.nan
    m = float(v.mean())
    if v.size < 2:
        return m, math.nan, math.nan
    half = float(stats.t.ppf(0.975, v.size - 1) * v.std(ddof=1) / math.sqrt(v.size))
    return m, m - half, m + half


def _significant(values: np.ndarray, min_size: float) -> bool:
    """A mean that is both clear (two-sided t-test p < 0.005, for the many sentences tested) and
    material (``|mean| > min_size``)."""
    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    if v.size < 3 or abs(v.mean()) <= min_size:
        return False
    sd = v.std(ddof=1)
    if sd == 0:
        return True
    t = abs(v.mean()) / (sd / math.sqrt(v.size))
    return bool(2 * stats.t.sf(t, v.size - 1) < 0.005)


def estimate_noise(data: Any, *, noise_per_m: float | None = None) -> tuple[float, str]:
    """Noise level of the curvature measurements [1/m] and where it came from.

    Priority: ``noise_per_m`` when given (the user's value wins), replicate trials, a
    ``kappa_std_per_m`` column, the scatter within sweeps.

    Returns
    -------
    noise_per_m : float
    source : str
        ``"--noise-per-m"``, ``"replicate trials"``, ``"kappa_std_per_m column"`` or
        ``"scatter within sweeps"``.

    Raises
    ------
    ParamsError
        ``noise_per_m`` is not a finite positive number.
    DataError
        No source of a noise level exists in the data and none was given.
    """
    if noise_per_m is not None:
        if not (noise_per_m > 0 and math.isfinite(noise_per_m)):  # (inf was taken)
            raise ParamsError(f"--noise-per-m must be a finite number > 0, got {noise_per_m}")
        return float(noise_per_m), "--noise-per-m"
    d = data if isinstance(data, _Data) else _as_data(data)
    # replicate trials: equal commanded point, different trials
    if np.unique(d.trial).size >= 2:
        keys = np.stack([np.round(d.x_t, 6), d.x_b, d.x_d, d.direction], axis=1)
        _, grp = np.unique(keys, axis=0, return_inverse=True)
        grp = grp.ravel()
        ss, dof = 0.0, 0
        for g in np.unique(grp):
            y = d.kappa[grp == g]
            if y.size >= 2:
                ss += float(((y - y.mean()) ** 2).sum())
                dof += y.size - 1
        if dof >= 5:
            return math.sqrt(ss / dof), "replicate trials"
    if d.kappa_std is not None and np.isfinite(d.kappa_std).sum() >= 3:
        s = d.kappa_std[np.isfinite(d.kappa_std)]
        return float(math.sqrt(np.mean(s**2))), "kappa_std_per_m column"
    est = []
    for s in range(d.n_sweeps):
        idx = np.flatnonzero(d.sweep == s)
        if idx.size < 3:
            continue
        idx = idx[np.argsort(d.x_t[idx], kind="stable")]
        x, y = d.x_t[idx], d.kappa[idx]
        x0, x1, x2 = x[:-2], x[1:-1], x[2:]
        span = x2 - x0
        ok = span > 0
        w = np.where(ok, (x2 - x1) / np.where(ok, span, 1), 0.5)
        r = y[1:-1] - (w * y[:-2] + (1 - w) * y[2:])
        est.append(r**2 / (1 + w**2 + (1 - w) ** 2))
    if not est:
        raise DataError(
            "cannot estimate the noise level: no replicate trials, no kappa_std_per_m column and "
            "no sweep with 3 or more points; pass --noise-per-m"
        )
    e = np.concatenate(est)
    # median of chi^2_1 is 0.4549: a robust variance estimate that ignores a few kinks
    return float(math.sqrt(np.median(e) / 0.45494)), "scatter within sweeps"


# ----------------------------------------------------------------------------------------------
# The fast evaluator
# ----------------------------------------------------------------------------------------------


class _Evaluator:
    """Model curvature at the measurement points for a structure (free base keys + effects)."""

    def __init__(self, d: _Data, base: ModelParams, free: Sequence[str], n_grid: int):
        self.d = d
        self.base = base
        self.free = tuple(free)
        keys = np.stack([d.x_b, d.x_d, d.direction], axis=1)
        cond, inv = np.unique(keys, axis=0, return_inverse=True)
        self.cond = cond
        self.cidx = inv.ravel()
        self.pts = OperatingPoints.build(cond[:, 0:1], cond[:, 1:2], cond[:, 2:3], base)
        self.kmax = float(max(np.max(d.kappa) * 1.5 + 10.0, 20.0))
        u = np.linspace(0.0, 1.0, n_grid)
        self.u = u**1.6
        self._geo_cache: dict[float, np.ndarray] = {}
        self._offset = None

    # structure: tuple of effect classes; theta: free base values then effect values
    def split(self, struct: Sequence[type[Effect]], theta: np.ndarray):
        nb = len(self.free)
        p = (
            self.base.replace(**dict(zip(self.free, map(float, theta[:nb]), strict=True)))
            if nb
            else self.base
        )
        vals, i = [], nb
        for eff in struct:
            k = len(eff.parameters)
            vals.append((eff, np.asarray(theta[i : i + k], float)))
            i += k
        return p, vals

    def _geo(self, p: ModelParams, K: np.ndarray) -> np.ndarray:
        key = p.kappa_pc_per_m
        g = self._geo_cache.get(key)
        if g is None:
            g = np.asarray(_model.geometric_stroke(K, self.pts.x_b_mm, p), float)
            if len(self._geo_cache) > 64:
                self._geo_cache.clear()
            self._geo_cache[key] = g
        return g

    def grid(self, struct, theta):
        """Stroke on the curvature grid: (K, X) of shape (n_cond, n_grid), rest curvature."""
        p0, vals = self.split(struct, theta)
        upd: dict[str, float] = {}
        for eff, v in vals:
            upd.update(eff.params_update(v, p0))
        p = p0.replace(**upd) if upd else p0
        k_rest = p.kappa_pc_per_m
        K = np.broadcast_to(
            k_rest + (max(self.kmax, k_rest + 10.0) - k_rest) * self.u,
            (self.cond.shape[0], self.u.size),
        )
        geo = self._geo(p, K)
        logf = np.zeros((self.cond.shape[0], 1))
        for eff, v in vals:
            logf = logf + eff.log_friction(v, self.pts)
        f = np.asarray(_model.friction_factor(self.pts.x_b_mm, self.pts.x_d_mm, p), float) * np.exp(
            logf
        )
        X = geo + f * np.asarray(_model.elastic_stroke_unit(K, p), float)
        for eff, v in vals:
            X = X + eff.stroke_offset(v, K, k_rest, self.pts)
        X = np.maximum.accumulate(X, axis=1)
        return K, X, k_rest

    def kappa(
        self, struct, theta, x_t: np.ndarray | None = None, cidx: np.ndarray | None = None
    ) -> np.ndarray:
        """Model curvature at strokes ``x_t`` of conditions ``cidx`` (default: the data)."""
        K, X, _ = self.grid(struct, theta)
        if x_t is None:
            x_t, cidx = self.d.x_t, self.cidx
        nc, m = X.shape
        lo, hi = X[:, 0], X[:, -1]
        span = float(np.max(hi - np.minimum(lo, 0.0))) + float(np.max(np.abs(x_t))) + 1.0
        off = np.arange(nc)[:, None] * (4.0 * span)
        xq = np.clip(x_t, lo[cidx], hi[cidx])
        k = np.interp(xq + off[cidx, 0], (X + off).ravel(), K.ravel())
        above = x_t > hi[cidx]
        if np.any(above):
            slope = (K[:, -1] - K[:, -2]) / np.maximum(X[:, -1] - X[:, -2], 1e-12)
            k = np.where(above, K[cidx, -1] + (x_t - hi[cidx]) * slope[cidx], k)
        return k

    def stroke_at(self, struct, theta, kappa: np.ndarray) -> np.ndarray:
        """Model stroke [mm] at the measured curvature of each data point (exact forward)."""
        p0, vals = self.split(struct, theta)
        em = EffectModel(params=p0, effects=tuple(vals))
        pts = OperatingPoints.build(self.d.x_b, self.d.x_d, self.d.direction, self.base)
        return em.stroke(kappa, pts)


@dataclass
class _Fit:
    struct: tuple
    theta: np.ndarray
    pred: np.ndarray
    rss: float
    rmse: float
    cv_rmse: float
    bic: float
    k: int
    std: np.ndarray
    cv_pred: np.ndarray


def _bounds(free: Sequence[str], struct: Sequence[type[Effect]]):
    lb, ub, sc = [], [], []
    for key in free:
        lo, hi, s = _BASE_BOUNDS[key]
        lb.append(lo)
        ub.append(hi)
        sc.append(s)
    for eff in struct:
        for p in eff.parameters:
            lb.append(p.lower)
            ub.append(p.upper)
            sc.append(p.scale)
    return np.array(lb), np.array(ub), np.array(sc)


def _lsq(ev: _Evaluator, struct, x0, mask, max_nfev):
    lb, ub, sc = _bounds(ev.free, struct)
    x0 = np.clip(np.asarray(x0, float), lb, ub)
    y = ev.d.kappa
    if x0.size == 0:
        return x0, None

    def fun(th):
        return (ev.kappa(struct, th) - y)[mask]

    res = optimize.least_squares(
        fun, x0, bounds=(lb, ub), x_scale=sc, method="trf", xtol=1e-9, ftol=1e-9, max_nfev=max_nfev
    )
    return res.x, res.jac


def _fit_structure(ev: _Evaluator, struct, starts, folds, settings) -> _Fit:
    y = ev.d.kappa
    n = y.size
    all_mask = np.ones(n, bool)
    best = None
    for x0 in starts:
        th, jac = _lsq(ev, struct, x0, all_mask, settings.max_nfev)
        pred = ev.kappa(struct, th)
        rss = float(((pred - y) ** 2).sum())
        if best is None or rss < best[2]:
            best = (th, jac, rss, pred)
    th, jac, rss, pred = best
    k = th.size
    cv_pred = np.empty(n)
    for f in np.unique(folds):
        test = folds == f
        th_f, _ = _lsq(ev, struct, th, ~test, settings.max_nfev) if k else (th, None)
        cv_pred[test] = ev.kappa(struct, th_f)[test]
    cv_rmse = float(np.sqrt(np.mean((cv_pred - y) ** 2)))
    rmse = math.sqrt(rss / n)
    bic = n * math.log(max(rss, 1e-300) / n) + k * math.log(n)
    std = np.full(k, math.nan)
    if jac is not None and n > k:
        s2 = rss / (n - k)
        try:
            cov = np.linalg.pinv(jac.T @ jac) * s2
            std = np.sqrt(np.maximum(np.diag(cov), 0.0))
        except np.linalg.LinAlgError:
            pass
    return _Fit(tuple(struct), th, pred, rss, rmse, cv_rmse, bic, k, std, cv_pred)


def _starts(
    ev: _Evaluator, prev: _Fit | None, struct, new: type[Effect] | None
) -> list[np.ndarray]:
    base_vals = np.array([getattr(ev.base, k) for k in ev.free], float)
    if prev is None:
        head = base_vals
    else:
        head = prev.theta
    if new is None:
        return [head]
    starts = [np.concatenate([head, new.values(None)])]
    for extra in getattr(new, "extra_starts", ()):
        starts.append(np.concatenate([head, new.values(extra)]))
    return starts


def _make_folds(d: _Data, n_folds: int, seed: int) -> tuple[np.ndarray, str]:
    if d.n_sweeps >= 3:
        k = min(n_folds, d.n_sweeps)
        rng = np.random.default_rng(seed)
        perm = rng.permutation(d.n_sweeps)
        fold_of_sweep = np.empty(d.n_sweeps, int)
        fold_of_sweep[perm] = np.arange(d.n_sweeps) % k
        return fold_of_sweep[d.sweep], "sweeps"
    k = min(n_folds, d.n)
    order = np.argsort(d.x_t, kind="stable")
    folds = np.empty(d.n, int)
    folds[order] = np.arange(d.n) % k
    return folds, "points"


def _columns(ev: _Evaluator, struct, theta, idx: Sequence[int]) -> np.ndarray:
    """Finite-difference sensitivity columns d kappa / d theta_i (scaled by parameter scale)."""
    lb, ub, sc = _bounds(ev.free, struct)
    base = ev.kappa(struct, theta)
    cols = []
    for i in idx:
        h = 1e-3 * sc[i]
        th = theta.copy()
        if th[i] + h > ub[i]:
            h = -h
        th[i] += h
        cols.append((ev.kappa(struct, th) - base) / h * sc[i])
    return np.array(cols).T if cols else np.zeros((base.size, 0))


def _r2_in_span(col: np.ndarray, basis: np.ndarray) -> float:
    if basis.shape[1] == 0 or not np.any(col):
        return 0.0
    coef, *_ = np.linalg.lstsq(basis, col, rcond=None)
    res = col - basis @ coef
    tot = float(col @ col)
    return 1.0 - float(res @ res) / tot if tot > 0 else 0.0


def _separate(a: str, b: str) -> str:
    s = _SEPARATE.get(frozenset({a, b}))
    if s:
        return s
    ea, eb = get_effect(a), get_effect(b)
    return f"{a}: {ea.separate_by}; {b}: {eb.separate_by}"


# ----------------------------------------------------------------------------------------------
# Where they disagree
# ----------------------------------------------------------------------------------------------


def _fmt_ci(m: float, lo: float, hi: float, unit: str, scale: float = 1.0, digits: int = 2) -> str:
    if not math.isfinite(lo):
        return f"{m * scale:.{digits}f}{unit}"
    lo_s, hi_s = f"{lo * scale:.{digits}f}", f"{hi * scale:.{digits}f}"
    return f"{m * scale:.{digits}f}{unit} (95 % CI {lo_s} to {hi_s}{unit})"


def _unit_means(values: np.ndarray, units: np.ndarray) -> np.ndarray:
    """Means per unit (sweep), used as independent samples for confidence intervals."""
    out = []
    for u in np.unique(units):
        v = values[units == u]
        v = v[np.isfinite(v)]
        if v.size:
            out.append(v.mean())
    return np.array(out)


def where_they_disagree(
    d: Any,
    kappa_model: np.ndarray,
    stroke_model: np.ndarray | None,
    *,
    noise_per_m: float,
    noise_source: str = "",
    n_rot: np.ndarray | None = None,
) -> tuple[str, ...]:
    """Sentences on the residual structure against X_t, X_b, X_d and direction.

    Confidence intervals (95 %, Student t) take sweeps as the independent units when there are
    three or more, else points. Only structure whose interval excludes zero is stated.

    Parameters
    ----------
    d : measurements
        The data (``x_t_mm``, ``x_b_mm``, ``x_d_mm``, ``kappa_per_m``, optional direction).
    kappa_model : ndarray
        Model curvature at each point [1/m].
    stroke_model : ndarray or None
        Model stroke at each point's measured curvature [mm]; enables the stroke-gap sentences.
    noise_per_m : float
        Noise level [1/m].
    noise_source : str
        Where the noise level came from.
    n_rot : ndarray, optional
        Turns left on the spool per point (for the "wire left on the spool" wording).

    Returns
    -------
    tuple of str
    """
    dd = d if isinstance(d, _Data) else _as_data(d)
    r = dd.kappa - np.asarray(kappa_model, float)
    units = dd.sweep if dd.n_sweeps >= 3 else np.arange(dd.n)
    rmse = float(np.sqrt(np.mean(r**2)))
    out: list[str] = []
    small = 0.25 * noise_per_m
    m, lo, hi = _t_ci(_unit_means(r, units))
    src = f" ({noise_source})" if noise_source else ""
    verdict = (
        "at the noise level"
        if rmse <= 1.2 * noise_per_m
        else f"{rmse / noise_per_m:.1f} times the noise level"
    )
    out.append(
        f"RMSE {rmse:.2f} 1/m against a noise level of {noise_per_m:.2f} 1/m{src}: {verdict}."
    )
    if _significant(_unit_means(r, units), small):
        word = "bends more" if m > 0 else "bends less"
        out.append(
            f"Overall the tip {word} than the model predicts: measured minus model curvature "
            f"{_fmt_ci(m, lo, hi, ' 1/m')}."
        )
    # stroke gap: how much more stroke the tip needed than the model says
    if stroke_model is not None:
        xs = np.asarray(stroke_model, float)
        use = (dd.kappa > max(3 * noise_per_m, 1.0)) & (xs > 1e-3) & (dd.x_t > 0)
        gap = np.full(dd.n, np.nan)
        gap[use] = dd.x_t[use] / xs[use] - 1.0
        if use.sum() >= 4:
            for var, label, unit, more_phrase in (
                ("x_d", "X_d", "mm", "the wire left on the spool"),
                ("x_b", "X_b", "mm", "the bending length X_b"),
            ):
                vals = getattr(dd, var)
                levels = np.unique(vals[use])
                parts, means = [], []
                sig = []
                for lev in levels:
                    sel = use & (vals == lev)
                    um = _unit_means(gap[sel], units[sel])
                    gm, glo, ghi = _t_ci(um)
                    means.append((lev, gm, glo, ghi))
                    if _significant(um, 0.03):
                        sig.append(lev)
                if not sig:
                    continue
                prev_word = None
                for lev, gm, glo, ghi in means:
                    word = "under-predicts" if gm > 0 else "over-predicts"
                    sg = 1.0 if gm > 0 else -1.0
                    a, b = sorted((sg * glo, sg * ghi))
                    lead = "by" if word == prev_word else f"{word} the stroke by"
                    parts.append(
                        f"{lead} {_fmt_ci(sg * gm, a, b, ' %', 100, 0)} at {label} = {lev:g} {unit}"
                    )
                    prev_word = word
                sentence = "The model " + (
                    ", ".join(parts[:-1]) + " and " + parts[-1] if len(parts) > 1 else parts[0]
                )
                if len(levels) >= 2:
                    xv = vals[use]
                    if var == "x_d" and n_rot is not None:
                        xv = np.asarray(n_rot, float)[use]
                    res = stats.linregress(xv, gap[use]) if np.ptp(xv) > 0 else None
                    if res is not None and res.pvalue < 0.01:
                        grows = res.slope > 0
                        if var == "x_d" and n_rot is None:
                            grows = not grows  # more X_d = less wire on the spool
                        trend = "grows" if grows else "shrinks"
                        sentence += f", and the gap {trend} with {more_phrase}"
                out.append(sentence + ".")
    # against X_t: low vs high stroke within each sweep
    frac = np.zeros(dd.n)
    for s in range(dd.n_sweeps):
        idx = dd.sweep == s
        xmax = dd.x_t[idx].max()
        frac[idx] = dd.x_t[idx] / xmax if xmax > 0 else 0
    low, high = frac <= 1 / 3, frac >= 2 / 3
    if low.sum() >= 3 and high.sum() >= 3:
        ml = _t_ci(_unit_means(r[low], units[low]))
        mh = _t_ci(_unit_means(r[high], units[high]))
        dlh = (
            _unit_means(r[low], units[low]) - _unit_means(r[high], units[high])
            if dd.n_sweeps >= 3
            else np.array([])
        )
        if _significant(dlh, small):
            where = (
                "is concentrated at low stroke"
                if abs(ml[0]) > abs(mh[0])
                else "grows with the stroke"
            )
            out.append(
                f"Against X_t: the residual is {_fmt_ci(*ml, ' 1/m')} in the first third of each "
                f"sweep's stroke and {_fmt_ci(*mh, ' 1/m')} in the last third; the disagreement "
                f"{where}."
            )
    zero = dd.x_t <= 1e-9
    if zero.sum() >= 3:
        mz = _t_ci(r[zero])
        if _significant(r[zero], small):
            out.append(
                f"At zero stroke the tip's curvature differs from the model's rest shape by "
                f"{_fmt_ci(*mz, ' 1/m')}."
            )
    if dd.has_direction:
        up, dn = dd.direction > 0, dd.direction < 0
        if up.sum() >= 3 and dn.sum() >= 3:
            mu = _t_ci(_unit_means(r[up], units[up]))
            md = _t_ci(_unit_means(r[dn], units[dn]))
            # paired by (X_d, X_b, trial): pulling minus releasing
            diffs = []
            for key in np.unique(np.stack([dd.x_d, dd.x_b, dd.trial], 1), axis=0):
                sel = (dd.x_d == key[0]) & (dd.x_b == key[1]) & (dd.trial == key[2])
                a, b = r[sel & up], r[sel & dn]
                if a.size and b.size:
                    diffs.append(a.mean() - b.mean())
            dm = _t_ci(np.array(diffs))
            if _significant(np.array(diffs), small):
                out.append(
                    f"Direction matters: pulling, the residual is {_fmt_ci(*mu, ' 1/m')}; "
                    f"releasing, {_fmt_ci(*md, ' 1/m')} (pulling minus releasing "
                    f"{_fmt_ci(*dm, ' 1/m')}): a loop the model does not have."
                )
    if len(out) == 1:
        out.append("No structure against X_t, X_b, X_d or direction beyond the noise.")
    return tuple(out)


# ----------------------------------------------------------------------------------------------
# Diagnose
# ----------------------------------------------------------------------------------------------


def diagnose(
    data: Any,
    *,
    base: str | ModelParams | Path | None = "seed-eq1",
    noise_per_m: float | None = None,
    free: Sequence[str] | None = None,
    settings: DiscrepancySettings | None = None,
) -> DiscrepancyReport:
    """Find where the model disagrees with the measurements and which effects are missing.

    Parameters
    ----------
    data : Measurements
        ``x_t_mm``, ``x_b_mm``, ``x_d_mm``, ``kappa_per_m`` and optionally ``direction``,
        ``trial``, ``kappa_std_per_m`` (see :mod:`coast_vision.measurements`).
    base : {"seed-eq1", "seed-eq4"}, path or ModelParams
        The base model. Its contained effects (non-neutral Eq. 4 keys) are not candidates.
    noise_per_m : float, optional
        Noise level [1/m]. Given, it is used (it wins over the replicates' spread and a std
        column); else the level is estimated from those (see :func:`estimate_noise`).
    free : sequence of str, optional
        Base keys refitted at every step (``eta``, ``mu_inn``, ``mu_poly``, ``kappa_pc_per_m``).
        Default: the keys of the effects the base contains (none for seed-eq1).
    settings : DiscrepancySettings, optional

    Returns
    -------
    DiscrepancyReport

    Raises
    ------
    DataError
        Too few or non-finite measurements.
    ParamsError
        An unknown base, candidate or free key.
    """
    s = settings or DiscrepancySettings()
    d = _as_data(data)
    base_name, params = resolve_base(base)
    contains = tuple(n for n, e in EFFECTS.items() if e.contained_in(params))
    if free is None:
        keys: list[str] = []
        for n in contains:
            for k in get_effect(n).model_keys:
                if k in _BASE_BOUNDS and k not in keys:
                    keys.append(k)
        free = tuple(keys)
    for k in free:
        if k not in _BASE_BOUNDS:
            raise ParamsError(f"free base key {k!r} not supported; use {', '.join(_BASE_BOUNDS)}")
    noise, noise_src = estimate_noise(d, noise_per_m=noise_per_m)
    noise = max(noise, 1e-6)
    names = s.candidates or tuple(EFFECTS)
    not_tested: list[str] = []
    cands: list[type[Effect]] = []
    for nme in names:
        e = get_effect(nme)
        if nme in contains:
            continue
        if e.needs_direction and not d.has_direction:
            not_tested.append(f"{nme}: needs the stroke swept both up and down (a direction "
                              "column holding both signs; "
                              + ("this one holds one sign only)" if np.any(d.direction != 0)
                                 else "there is none)"))
            continue
        if "x_d" in e.depends_on and np.unique(d.x_d).size < 2:
            not_tested.append(f"{nme}: needs at least two X_d values")
            continue
        cands.append(e)
    ev = _Evaluator(d, params, free, s.n_grid)
    folds, _unit = _make_folds(d, s.cv_folds, s.seed)
    n = d.n
    thr = s.k_noise * noise / math.sqrt(n)
    thr_conf = s.k_confound * noise / math.sqrt(n)

    theta0 = np.array([getattr(params, k) for k in free], float)
    pred_before = ev.kappa((), theta0)
    rmse_before = float(np.sqrt(np.mean((pred_before - d.kappa) ** 2)))
    current = _fit_structure(ev, (), _starts(ev, None, (), None), folds, s)
    base_fitted_rmse = current.rmse
    stroke_before = ev.stroke_at((), theta0, np.maximum(d.kappa, params.kappa_pc_per_m))
    nrot = np.asarray(_model.n_rot(d.x_d, params), float) if params.wound_length_mm > 0 else None
    where = where_they_disagree(
        d, pred_before, stroke_before, noise_per_m=noise, noise_source=noise_src, n_rot=nrot
    )

    def forward(pool: list[type[Effect]]):
        steps: list[Step] = []
        stages = [pred_before, base_fit.pred] if free else [pred_before]
        confounds: list[Confound] = []
        cur = base_fit
        remaining = list(pool)
        while remaining and len(steps) < s.max_effects:
            fits: dict[str, _Fit] = {}
            for e in remaining:
                struct = cur.struct + (e,)
                fits[e.name] = _fit_structure(ev, struct, _starts(ev, cur, struct, e), folds, s)
            passes = {
                nm: (cur.cv_rmse - f.cv_rmse > thr) and (cur.bic - f.bic > s.min_bic_drop)
                for nm, f in fits.items()
            }
            best_cv = min(f.cv_rmse for f in fits.values())
            near = [nm for nm, f in fits.items() if f.cv_rmse - best_cv <= thr_conf and passes[nm]]
            scores = tuple(
                CandidateScore(nm, f.rmse, f.cv_rmse, f.bic, f.k, passes[nm])
                for nm, f in sorted(fits.items(), key=lambda kv: kv[1].cv_rmse)
            )
            if not near:
                break
            chosen = min(near, key=lambda nm: (fits[nm].bic, fits[nm].cv_rmse))
            f = fits[chosen]
            d_chosen = f.pred - cur.pred
            for other in near:
                if other == chosen:
                    continue
                d_other = fits[other].pred - cur.pred
                den = float(np.linalg.norm(d_chosen) * np.linalg.norm(d_other))
                corr = float(d_chosen @ d_other) / den if den > 0 else 0.0
                if corr < 0.9:
                    continue  # equally good but for different reasons: not a confound
                confounds.append(
                    Confound(
                        (chosen, other),
                        f"near-equal held-out RMSE ({f.cv_rmse:.3f} vs {fits[other].cv_rmse:.3f} "
                        f"1/m, within {thr_conf:.3f}) with the same correction (correlation "
                        f"{corr:.3f}); {chosen} added for its lower BIC "
                        f"({f.bic:.1f} vs {fits[other].bic:.1f})",
                        _separate(chosen, other),
                    )
                )
            steps.append(
                Step(
                    effect=chosen,
                    rmse_per_m=f.rmse,
                    cv_rmse_per_m=f.cv_rmse,
                    bic=f.bic,
                    delta_cv_per_m=cur.cv_rmse - f.cv_rmse,
                    delta_bic=cur.bic - f.bic,
                    score=f.cv_rmse,
                    params=_param_estimates(free, f),
                    candidates=scores,
                )
            )
            stages.append(f.pred)
            cur = f
            remaining = [e for e in remaining if e.name != chosen]
        return steps, stages, confounds, cur, remaining

    base_fit = current
    steps, stages, confounds, current, remaining = forward(cands)
    # swap refinement: greedy addition can take a look-alike early (a compliance with a tiny
    # kappa_0 standing in for slack before the friction is known); try replacing each added
    # effect by each candidate left out, keep a swap that lowers BIC by > 2 without a worse CV
    swaps: list[str] = []
    for _ in range(3):
        improved = False
        for i, a in enumerate(current.struct):
            for b in [e for e in cands if e not in current.struct]:
                struct = current.struct[:i] + (b,) + current.struct[i + 1 :]
                head = current.theta[: len(free)]
                x0 = [np.concatenate([head] + [e.values(None) for e in struct])]
                trial = _fit_structure(ev, struct, x0, folds, s)
                if trial.bic < current.bic - 2.0 and trial.cv_rmse <= current.cv_rmse + thr_conf:
                    swaps.append(
                        f"{b.name} replaced {a.name} after the forward pass (BIC "
                        f"{current.bic:.1f} -> {trial.bic:.1f}, CV RMSE {current.cv_rmse:.3f} -> "
                        f"{trial.cv_rmse:.3f} 1/m)"
                    )
                    current = trial
                    improved = True
                    break
            if improved:
                break
        if not improved:
            break
    if swaps:
        keep = [e for e in cands if e in current.struct]
        steps, stages, confounds2, current, _ = forward(keep)
        confounds = confounds2
        remaining = [e for e in cands if e not in current.struct]

    # absorbed candidates: sensitivity columns in the span of the final model's
    confounded_names = {frozenset(c.effects) for c in confounds}
    if steps and remaining:
        basis_all = _columns(ev, current.struct, current.theta, range(current.theta.size))
        # columns per added effect
        spans: dict[str, np.ndarray] = {}
        i = len(free)
        for e in current.struct:
            k = len(e.parameters)
            spans[e.name] = basis_all[:, i : i + k]
            i += k
        for e in remaining:
            struct = current.struct + (e,)
            theta = np.concatenate([current.theta, e.neutral()])
            lbub = _bounds(free, struct)
            theta = np.clip(theta, lbub[0], lbub[1])
            cols = _columns(ev, struct, theta, range(current.theta.size, theta.size))
            cols = cols[:, np.any(cols != 0, axis=0)] if cols.size else cols
            if cols.shape[1] == 0:
                continue
            r2 = min(_r2_in_span(cols[:, j], basis_all) for j in range(cols.shape[1]))
            if r2 < s.confound_r2:
                continue

            # the smallest set of added effects (greedy forward) that absorbs it
            def r2_with(names: Sequence[str], cols: np.ndarray = cols) -> float:
                basis = np.concatenate(
                    [spans[nm] for nm in names] + [basis_all[:, : len(free)]], axis=1
                )
                return min(_r2_in_span(cols[:, j], basis) for j in range(cols.shape[1]))

            partners: tuple[str, ...] = ()
            while len(partners) < len(spans):
                nxt = max(
                    (nm for nm in spans if nm not in partners),
                    key=lambda nm: r2_with(partners + (nm,)),
                )
                partners = partners + (nxt,)
                if r2_with(partners) >= s.confound_r2:
                    break
            best_name = partners[0]
            partner = " + ".join(partners)
            key = frozenset({partner, e.name})
            if key in confounded_names:
                continue
            confounded_names.add(key)
            pn = best_name or partner
            confounds.append(
                Confound(
                    (*partners, e.name),
                    f"{e.name} was not added, but on these data its effect on the curvature lies "
                    f"within what {partner} already fit{'s' if len(partners) == 1 else ''} "
                    f"(R^2 = {r2:.4f}); the fitted parameters of {partner} may carry {e.name}",
                    _separate(pn, e.name),
                )
            )

    final = current
    stroke_after = ev.stroke_at(
        final.struct, final.theta, np.maximum(d.kappa, params.kappa_pc_per_m)
    )
    where_after = where_they_disagree(
        d, final.pred, stroke_after, noise_per_m=noise, noise_source=noise_src, n_rot=nrot
    )
    groups = []
    for xd in np.unique(d.x_d):
        for xb in np.unique(d.x_b[d.x_d == xd]):
            sel = (d.x_d == xd) & (d.x_b == xb)
            groups.append(
                GroupRMSE(
                    float(xd),
                    float(xb),
                    int(sel.sum()),
                    tuple(float(np.sqrt(np.mean((st[sel] - d.kappa[sel]) ** 2))) for st in stages),
                )
            )
    curves = []
    for c in range(ev.cond.shape[0]):
        sel = ev.cidx == c
        xmax = float(d.x_t[sel].max()) if sel.any() else 0.0
        xt = np.linspace(0.0, max(xmax, 1e-6), 80)
        ci = np.full(xt.size, c)
        curves.append(
            Curve(
                float(ev.cond[c, 1]),
                float(ev.cond[c, 0]),
                float(ev.cond[c, 2]),
                xt,
                ev.kappa((), theta0, xt, ci),
                ev.kappa(final.struct, final.theta, xt, ci),
            )
        )
    return DiscrepancyReport(
        base=base_name,
        base_contains=contains,
        free_base_params=tuple(free),
        n_points=n,
        n_sweeps=d.n_sweeps,
        noise_per_m=noise,
        noise_source=noise_src,
        rmse_before_per_m=rmse_before,
        rmse_base_fitted_per_m=base_fitted_rmse,
        rmse_after_per_m=final.rmse,
        effects_added=tuple(st.effect for st in steps),
        steps=tuple(steps),
        final_params=_param_estimates(free, final),
        where=where,
        where_after=where_after,
        confounded=tuple(confounds),
        not_tested=tuple(not_tested),
        groups=tuple(groups),
        threshold_cv_per_m=thr,
        notes=tuple(swaps),
        x_t_mm=d.x_t,
        x_b_mm=d.x_b,
        x_d_mm=d.x_d,
        direction=d.direction,
        kappa_per_m=d.kappa,
        kappa_before_per_m=pred_before,
        kappa_after_per_m=final.pred,
        curves=tuple(curves),
    )


def _param_estimates(free: Sequence[str], f: _Fit) -> tuple[ParamEstimate, ...]:
    out = []
    i = 0
    for key in free:
        unit = "1/m" if key.endswith("_per_m") else "-"
        out.append(ParamEstimate("base", key, float(f.theta[i]), float(f.std[i]), unit))
        i += 1
    for e in f.struct:
        for p in e.parameters:
            out.append(ParamEstimate(e.name, p.name, float(f.theta[i]), float(f.std[i]), p.unit))
            i += 1
    return tuple(out)


# ----------------------------------------------------------------------------------------------
# Camera frames with a command log
# ----------------------------------------------------------------------------------------------


def read_command_log(path: str | Path) -> dict[str, np.ndarray]:
    """Read a commands log CSV: ``frame, x_t_mm, x_b_mm, x_d_mm[, direction, trial]``.

    Returns
    -------
    dict of ndarray
        ``frame`` (int), ``x_t_mm``, ``x_b_mm``, ``x_d_mm`` (float), and ``direction`` /
        ``trial`` (str) when present.

    Raises
    ------
    DataError
        Missing or unreadable file (not UTF-8 text), missing columns, rows that do not parse,
        frame indices that are not whole numbers, negative or repeated, or commanded positions
        that are NaN or inf (the file's lines listed).
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise DataError(f"{p}: no such command log") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise DataError(f"{p}: cannot read ({exc}); expected a command log CSV") from None
    kept = [
        (n, line)
        for n, line in enumerate(text.splitlines(), start=1)
        if line.strip() and not line.lstrip().startswith("#")
    ]
    reader = csv.DictReader(line for _, line in kept)
    rows, line_no = [], []  # each row's line in the file (comments and blank lines counted)
    for row in reader:
        rows.append(row)
        line_no.append(kept[reader.line_num - 1][0])
    need = ("frame", "x_t_mm", "x_b_mm", "x_d_mm")
    if not rows:
        raise DataError(f"{p}: empty command log; expected columns {', '.join(need)}")
    missing = [c for c in need if c not in rows[0]]
    if missing:
        raise DataError(
            f"{p}: missing column(s) {', '.join(missing)}; "
            f"expected {', '.join(need)}[, direction, trial]"
        )
    out: dict[str, list] = {c: [] for c in need}
    opt = [c for c in ("direction", "trial") if c in rows[0]]
    for c in opt:
        out[c] = []
    bad, fractional, negative, non_finite, repeated = [], [], [], [], []
    first_line: dict[int, int] = {}  # frame index -> the line it is first on
    for i, row in zip(line_no, rows, strict=True):
        try:
            frame = float(row["frame"])
            values = [float(row[c]) for c in need[1:]]
            extra = [str(row[c]).strip() for c in opt]
        except (TypeError, ValueError):
            bad.append(i)
            continue
        nf = [f"{c} {row[c].strip()}" for c, v in zip(need[1:], values, strict=True)
              if not math.isfinite(v)]
        if nf:
            non_finite.append(f"{i} ({', '.join(nf)})")
        if not (math.isfinite(frame) and frame == int(frame)):
            fractional.append(f"{i} (frame {row['frame'].strip()})")
            continue
        if frame < 0:
            negative.append(f"{i} (frame {row['frame'].strip()})")
        elif int(frame) in first_line:
            repeated.append(f"{i} (frame {int(frame)}, as on line {first_line[int(frame)]})")
        else:
            first_line[int(frame)] = i
        out["frame"].append(int(frame))
        for c, v in zip(need[1:], values, strict=True):
            out[c].append(v)
        for c, v in zip(opt, extra, strict=True):
            out[c].append(v)
    if bad:
        raise DataError(f"{p}: lines {', '.join(map(str, bad[:10]))} do not parse as numbers")
    if fractional:
        raise DataError(
            f"{p}: frame indices must be whole numbers; line(s) {', '.join(fractional[:10])} "
            "are not"
        )
    if negative:
        raise DataError(
            f"{p}: frame indices count from 0; line(s) {', '.join(negative[:10])} are negative"
        )
    if repeated:
        raise DataError(
            f"{p}: each frame may have one row of commands; line(s) {', '.join(repeated[:10])} "
            "repeat a frame (the later row would silently replace the earlier): give each row "
            "its camera frame's index"
        )
    if non_finite:
        raise DataError(
            f"{p}: commanded positions must be finite numbers; line(s) "
            f"{', '.join(non_finite[:10])} are not; give every row's x_t_mm, x_b_mm, x_d_mm"
        )
    return {
        k: np.asarray(v) if k in ("frame", "direction", "trial") else np.asarray(v, float)
        for k, v in out.items()
    }


def measurements_from_frames(
    frames: Iterable[Any],
    log: Mapping[str, np.ndarray],
    *,
    mm_per_px: float | None = None,
    tip_settings: Any = None,
    on_frame: Any = None,
):
    """Measurements from camera frames and a command log: kappa per frame by ``measure_tip``.

    Parameters
    ----------
    frames : iterable of Frame or ndarray
        Frames (``coast_vision.frames.Frame`` with ``index``/``mm_per_px``, or plain images
        numbered from 0). A CoastError in a frame's place (``read_frames(on_error="yield")``,
        its ``index`` the frame's) is a frame that could not be read: dropped, as one without a
        wire is.
    log : mapping
        From :func:`read_command_log`; the ``frame`` column names the frame index of each row.
    mm_per_px : float, optional
        Pixel spacing; overrides the frames' own.
    tip_settings : optional
        Passed to ``measure_tip``.
    on_frame : callable, optional
        Called as ``on_frame(index, kappa_or_None)`` for progress.

    Returns
    -------
    Measurements
        With ``kappa_std_per_m`` from the tip stage; frames where no wire is found, or that
        could not be read, are dropped (an error if none is left).

    Raises
    ------
    SpacingMissing
        No pixel spacing (a SettingsError: the CLI's usage error, as for the other stages).
    DataError
        A bad pixel spacing; no frame whose index the log names (the log's frame range said);
        or none of those frames measured (the first one's reason said).
    """
    from .errors import CoastError, NoWireFound, SpacingMissing
    from .measurements import Measurements
    from .tip import measure_tip

    if mm_per_px is not None:
        from .frames import _positive_spacing

        mm_per_px = _positive_spacing(mm_per_px, DataError)
    want = {int(f): i for i, f in enumerate(log["frame"])}
    if not want:
        raise DataError("the command log has no rows")
    kappa = np.full(len(log["frame"]), np.nan)
    kstd = np.full(len(log["frame"]), np.nan)
    seen, failed = [], []  # frames the log names, and the first failures' reasons
    for j, fr in enumerate(frames):
        image = getattr(fr, "image", fr)
        index = getattr(fr, "index", None)  # (None: a plain image, or an error without one)
        idx = j if index is None else int(index)
        if idx not in want:
            continue
        if isinstance(fr, CoastError):  # a frame that could not be read
            seen.append(idx)
            if not failed:
                failed.append(f"frame {idx}: {fr}")
            if on_frame:
                on_frame(idx, None)
            continue
        scale = mm_per_px if mm_per_px is not None else getattr(fr, "mm_per_px", None)
        if scale is None:
            raise SpacingMissing("no pixel spacing for the camera frames; pass --mm-per-px")
        row = want[idx]
        seen.append(idx)
        try:
            tm = measure_tip(
                image,
                mm_per_px=scale,
                bending_length_mm=float(log["x_b_mm"][row]),
                settings=tip_settings,
            )
        except NoWireFound as exc:
            if len(failed) < 1:
                failed.append(f"frame {idx}: {exc}")
            if on_frame:
                on_frame(idx, None)
            continue
        kappa[row] = tm.kappa_per_m
        kstd[row] = tm.kappa_std_per_m
        if on_frame:
            on_frame(idx, tm.kappa_per_m)
    ok = np.isfinite(kappa)
    if ok.sum() == 0:
        if not seen:
            raise DataError(
                f"no frame of the source has an index the command log names (the log's "
                f"frames {min(want)}-{max(want)}): check --log frame numbers (0 is the first "
                "frame)")
        raise DataError(
            f"none of the {len(seen)} frames the command log names gave a tip curvature; the "
            f"first: {failed[0]}")
    kw = dict(
        x_t_mm=log["x_t_mm"][ok],
        x_b_mm=log["x_b_mm"][ok],
        x_d_mm=log["x_d_mm"][ok],
        kappa_per_m=kappa[ok],
    )
    if np.all(np.isfinite(kstd[ok]) & (kstd[ok] > 0)):
        kw["kappa_std_per_m"] = kstd[ok]
    if "direction" in log:
        kw["direction"] = direction_sign(np.asarray(log["direction"])[ok]).astype(int)
    if "trial" in log:
        kw["trial"] = np.asarray(log["trial"])[ok]
    return Measurements.from_arrays(**kw)


# ----------------------------------------------------------------------------------------------
# Report folder
# ----------------------------------------------------------------------------------------------


def report_markdown(rep: DiscrepancyReport) -> str:
    """The report as Markdown: steps, parameters, the group table, sentences, confounds."""
    lines = [f"# Model discrepancy: base {rep.base}", ""]
    lines.append(
        f"{rep.n_points} points in {rep.n_sweeps} sweeps; noise {rep.noise_per_m:.3f} 1/m "
        f"({rep.noise_source}); acceptance threshold on the CV RMSE "
        f"{rep.threshold_cv_per_m:.3f} 1/m "
        "and a BIC drop > 10."
    )
    lines += [
        "",
        f"RMSE before: {rep.rmse_before_per_m:.3f} 1/m; after: {rep.rmse_after_per_m:.3f} 1/m.",
        "",
    ]
    lines += ["## Where the base model disagrees", ""] + [f"- {w}" for w in rep.where] + [""]
    lines += ["## Effects added (in order)", ""]
    if not rep.steps:
        lines.append("None: no candidate beat the noise-tied threshold.")
    for i, st in enumerate(rep.steps, 1):
        ps = ", ".join(
            f"{p.name} = {p.value:.4g} +- {p.std:.2g} {p.unit}"
            for p in st.params
            if p.effect == st.effect
        )
        lines.append(
            f"{i}. **{st.effect}**: RMSE {st.rmse_per_m:.3f} 1/m, "
            f"CV RMSE {st.cv_rmse_per_m:.3f} 1/m "
            f"(-{st.delta_cv_per_m:.3f}), BIC -{st.delta_bic:.1f}; {ps}"
        )
    lines += [
        "",
        "## Final parameters",
        "",
        "| effect | parameter | value | std | unit |",
        "|---|---|---|---|---|",
    ]
    for p in rep.final_params:
        lines.append(f"| {p.effect} | {p.name} | {p.value:.5g} | {p.std:.2g} | {p.unit} |")
    lines += ["", "## RMSE per (X_d, X_b) group [1/m]", ""]
    head = "| X_d [mm] | X_b [mm] | n | " + " | ".join(rep.stage_names) + " |"
    lines += [head, "|" + "---|" * (3 + len(rep.stage_names))]
    for g in rep.groups:
        lines.append(
            f"| {g.x_d_mm:g} | {g.x_b_mm:g} | {g.n} | "
            + " | ".join(f"{v:.3f}" for v in g.rmse_per_m)
            + " |"
        )
    lines += ["", "## After the last step", ""] + [f"- {w}" for w in rep.where_after]
    if rep.confounded:
        lines += ["", "## Confounded", ""]
        for c in rep.confounded:
            lines.append(f"- {' / '.join(c.effects)}: {c.reason}. To separate: {c.separate_by}.")
    if rep.not_tested:
        lines += ["", "## Not tested", ""] + [f"- {t}" for t in rep.not_tested]
    if rep.notes:
        lines += ["", "## Notes", ""] + [f"- {t}" for t in rep.notes]
    return "\n".join(lines) + "\n"


#: The files :func:`write_report` writes into its folder, in order
REPORT_FILES = ("report.json", "report.md", "groups.csv", "residuals.csv", "residuals.png",
                "model_vs_data.png", "rmse_steps.png")


def write_report(rep: DiscrepancyReport, folder: str | Path) -> list[Path]:
    """Write ``report.json``, ``report.md``, ``groups.csv``, ``residuals.csv`` and three figures
    (``residuals.png``, ``model_vs_data.png``, ``rmse_steps.png``), all or none.

    Parameters
    ----------
    rep : DiscrepancyReport
        From :func:`diagnose`.
    folder : path-like
        Where they go (:data:`REPORT_FILES`); created if missing.

    Returns
    -------
    list of Path
        The files written.

    Raises
    ------
    OutputWriteError
        A file that could not be written, and why; none of the set is left (nor the folder,
        when this call made it).
    """
    from .io import json_text, render_to_bytes, write_outputs
    from .plots.discrepancy import plot_model_vs_data, plot_residuals, plot_rmse_steps

    out = Path(folder)
    texts = {
        "report.json": json_text(rep.to_dict()),
        "report.md": report_markdown(rep),
    }
    cols = [s.replace(" ", "_").replace("+", "plus_") for s in rep.stage_names]
    lines = ["x_d_mm,x_b_mm,n," + ",".join(f"rmse_{c}_per_m" for c in cols)]
    for g in rep.groups:
        lines.append(
            f"{g.x_d_mm:g},{g.x_b_mm:g},{g.n}," + ",".join(f"{v:.6g}" for v in g.rmse_per_m)
        )
    texts["groups.csv"] = "\n".join(lines) + "\n"
    lines = ["x_t_mm,x_b_mm,x_d_mm,direction,kappa_per_m,kappa_before_per_m,kappa_after_per_m"]
    for row in zip(
        rep.x_t_mm,
        rep.x_b_mm,
        rep.x_d_mm,
        rep.direction,
        rep.kappa_per_m,
        rep.kappa_before_per_m,
        rep.kappa_after_per_m,
        strict=True,
    ):
        lines.append(",".join(f"{v:.6g}" for v in row))
    texts["residuals.csv"] = "\n".join(lines) + "\n"
    data = {name: text.encode("utf-8") for name, text in texts.items()}
    # the figures drawn into a temporary folder first, then every file written together (on
    # a failure none is left, nor a folder made for them)
    def draw(d: Path) -> None:
        plot_residuals(rep, d / "residuals.png")
        plot_model_vs_data(rep, d / "model_vs_data.png")
        plot_rmse_steps(rep, d / "rmse_steps.png")

    data.update(render_to_bytes(draw))
    write_outputs([(out / name, data[name]) for name in REPORT_FILES])
    return [out / name for name in REPORT_FILES]
