"""A simulated plant: measurement sets from the bending-joint model with any chosen effects.

The plant is the base model (Eq. 1 or Eq. 4, or any ``ModelParams``) plus a set of effects from
:mod:`coast_vision.effects` with chosen parameter values. An experiment follows the seed's
design by default: stroke sweeps up and down at X_b = 30, 40, 50, 60 mm and X_d = 200 and
250 mm, each sweep from X_t = 0 to the stroke at which the plant reaches ``kappa_max_per_m``
(the operator sweeps until the tip is well bent), in ``n_steps`` equal steps. The true curvature
at each commanded stroke comes from the exact (bisection) inverse of
:class:`~coast_vision.effects.EffectModel`; Gaussian noise of ``noise_per_m`` (seeded) is added
to it. The workflow under test is never told the effects: they are in :attr:`PlantData.truth`.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..effects import EffectModel, OperatingPoints, direction_sign, get_effect
from ..model import ModelParams

__all__ = ["PlantDesign", "PlantData", "simulate", "plant_params", "random_effect", "SAMPLES",
           "write_samples"]


@dataclass(frozen=True)
class PlantDesign:
    """The experiment: which sweeps are run.

    Attributes
    ----------
    x_b_mm, x_d_mm : tuple of float
        Bending lengths and advancements (every combination is run).
    kappa_max_per_m : float
        Each sweep goes from X_t = 0 to the stroke giving this curvature in the plant.
    n_steps : int
        Commanded strokes per sweep direction (including both ends).
    directions : tuple of str
        ``("up", "down")``: a loading sweep then an unloading sweep; ``("up",)``: loading only.
    n_trials : int
        Repetitions of the whole design (replicate trials).
    report_std : bool
        Add a ``kappa_std_per_m`` column equal to the noise level.
    """

    x_b_mm: tuple[float, ...] = (30.0, 40.0, 50.0, 60.0)
    x_d_mm: tuple[float, ...] = (200.0, 250.0)
    kappa_max_per_m: float = 30.0
    n_steps: int = 13
    directions: tuple[str, ...] = ("up", "down")
    n_trials: int = 1
    report_std: bool = False

    def __post_init__(self) -> None:
        if self.n_steps < 2:
            raise ValueError("n_steps must be >= 2")
        if not self.directions or any(d not in ("up", "down") for d in self.directions):
            raise ValueError("directions must be a non-empty subset of ('up', 'down')")


@dataclass(frozen=True, eq=False)
class PlantData:
    """A simulated measurement set and its ground truth.

    Attributes
    ----------
    measurements : Measurements
        What the workflow sees (``coast_vision.measurements.Measurements``).
    kappa_true_per_m : ndarray
        Noise-free curvature at each point.
    truth : dict
        ``effects`` ({name: {param: value}}), ``base`` and ``noise_per_m``.
    """

    measurements: Any
    kappa_true_per_m: np.ndarray = field(repr=False)
    truth: dict


def plant_params(base: str | ModelParams = "seed-eq1") -> ModelParams:
    """Base parameters of the plant: ``"seed-eq1"``, ``"seed-eq4"`` or a ``ModelParams``."""
    from ..discrepancy import resolve_base

    return resolve_base(base)[1]


def simulate(
    effects: Mapping[str, Any] | Sequence[str] | None = None,
    *,
    base: str | ModelParams = "seed-eq1",
    design: PlantDesign | None = None,
    noise_per_m: float = 0.3,
    seed: int = 0,
) -> PlantData:
    """Simulate one experiment on a plant with the given effects.

    Parameters
    ----------
    effects : mapping or sequence, optional
        ``{name: {param: value}}`` (missing params take their start values) or names.
    base : str or ModelParams
        The plant's base model.
    design : PlantDesign, optional
        The sweeps (default: the seed's design).
    noise_per_m : float
        Standard deviation of the Gaussian curvature noise [1/m] (0 for none).
    seed : int
        Seed of the noise generator.

    Returns
    -------
    PlantData
    """
    from ..measurements import Measurements

    des = design or PlantDesign()
    params = plant_params(base)
    em = EffectModel.create(params, effects)
    rng = np.random.default_rng(seed)
    cols: dict[str, list] = {
        k: [] for k in ("x_t_mm", "x_b_mm", "x_d_mm", "direction", "trial", "kappa")
    }
    for trial in range(1, des.n_trials + 1):
        for xd in des.x_d_mm:
            for xb in des.x_b_mm:
                up = OperatingPoints.build(xb, xd, "up", params)
                x_max = float(em.stroke(des.kappa_max_per_m, up))
                ramp = np.linspace(0.0, x_max, des.n_steps)
                for direction in des.directions:
                    xt = ramp if direction == "up" else ramp[::-1]
                    pts = OperatingPoints.build(np.full(xt.size, xb), xd, direction, params)
                    k = em.curvature(xt, pts)
                    cols["x_t_mm"].append(xt)
                    cols["x_b_mm"].append(np.full(xt.size, xb))
                    cols["x_d_mm"].append(np.full(xt.size, xd))
                    cols["direction"].append(np.full(xt.size, direction))
                    cols["trial"].append(np.full(xt.size, trial))
                    cols["kappa"].append(k)
    arr = {k: np.concatenate(v) for k, v in cols.items()}
    kappa_true = arr["kappa"]
    kappa = kappa_true + (rng.normal(0.0, noise_per_m, kappa_true.size) if noise_per_m > 0 else 0.0)
    kw: dict[str, Any] = dict(
        x_t_mm=arr["x_t_mm"],
        x_b_mm=arr["x_b_mm"],
        x_d_mm=arr["x_d_mm"],
        kappa_per_m=kappa,
        direction=direction_sign(arr["direction"]).astype(int),
        trial=arr["trial"].astype(int),
    )
    if des.report_std:
        kw["kappa_std_per_m"] = np.full(kappa.size, float(noise_per_m))
    meas = Measurements.from_arrays(**kw)
    truth = {
        "effects": {
            eff.name: dict(zip(eff.param_names(), map(float, v), strict=True))
            for eff, v in em.effects
        },
        "base": base if isinstance(base, str) else "params",
        "noise_per_m": float(noise_per_m),
    }
    return PlantData(measurements=meas, kappa_true_per_m=kappa_true, truth=truth)


#: Ranges of effect sizes for randomized cases (clearly above the noise on the seed's design).
RANDOM_RANGES: dict[str, dict[str, tuple[float, float]]] = {
    "notch_friction": {"eta": (1.002, 1.008)},
    "spool_friction": {"mu_spool": (0.1, 0.4)},
    "proximal_friction": {"mu_proximal": (0.15, 0.5)},
    "path_friction": {"mu_path_inn": (0.0, 0.3), "mu_path_poly": (0.3, 0.8)},
    "precurvature": {"dkappa_pc_per_m": (1.5, 5.0)},
    "tendon_slack": {"slack_mm": (0.03, 0.1)},
    "hysteresis": {"hysteresis_mm": (0.03, 0.1)},
    "low_stroke_compliance": {"compliance_mm": (0.04, 0.12), "kappa_0_per_m": (2.0, 5.0)},
}


def random_effect(name: str, rng: np.random.Generator) -> dict[str, float]:
    """Random parameter values for effect ``name`` from :data:`RANDOM_RANGES`."""
    get_effect(name)
    return {k: float(rng.uniform(lo, hi)) for k, (lo, hi) in RANDOM_RANGES[name].items()}


#: The bundled measurement sets (``sample_images/bending/``): the two acts of
#: ``docs/seed_story.md``, on the seed's design with 0.3 1/m of noise (seed 7). ``seed_eq4``: the
#: packaged Eq. (4) plant, for ``coast model fit`` (the friction keys come back) and for
#: ``coast discrepancy --base seed-eq1`` (the friction effects are named); ``seed_eq4_compliance``:
#: Eq. (4) plus the low-stroke compliance the seed saw and did not model, for ``coast discrepancy
#: --base seed-eq4``.
SAMPLES: dict[str, dict[str, Any]] = {
    "seed_eq4": {"effects": None, "base": "seed-eq4", "noise_per_m": 0.3, "seed": 7},
    "seed_eq4_compliance": {
        "effects": {"low_stroke_compliance": {"compliance_mm": 0.15, "kappa_0_per_m": 3.0}},
        "base": "seed-eq4", "noise_per_m": 0.3, "seed": 7},
}


def write_samples(out_dir: str | os.PathLike) -> list[Path]:
    """Write every entry of :data:`SAMPLES` as a measurement CSV into ``out_dir``, and
    ``truth.json`` (per file: the plant's base, effects, noise and seed, the design, and the
    noise-free curvature of every row).

    Returns
    -------
    list of Path
        The files written.
    """
    from ..io import write_json_atomic
    from ..measurements import write_measurements

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written, truth = [], {}
    for name, kw in SAMPLES.items():
        pd = simulate(kw["effects"], base=kw["base"], noise_per_m=kw["noise_per_m"],
                      seed=kw["seed"])
        p = out / f"{name}.csv"
        write_measurements(p, pd.measurements)
        written.append(p)
        truth[p.name] = {**pd.truth, "seed": kw["seed"], "design": asdict(PlantDesign()),
                         "kappa_true_per_m": [float(v) for v in pd.kappa_true_per_m]}
    write_json_atomic(out / "truth.json", truth)
    written.append(out / "truth.json")

    lines = [
        "# Bending-joint measurement samples (simulated by coast_vision.sim.plant; regenerate",
        "# with `python -m coast_vision.sim.plant sample_images/bending`)",
        "",
        "Measurement CSVs (x_t_mm, x_b_mm, x_d_mm, kappa_per_m, direction, trial) as the",
        "camera stage gives them over the seed's design: stroke sweeps up and down at X_b = 30,",
        "40, 50, 60 mm and X_d = 200, 250 mm, 13 strokes each (208 rows), curvature noise",
        "0.3 1/m (seed 7).",
        "The plants are the two acts of docs/seed_story.md; truth.json has each plant's base,",
        "effects and noise, and the noise-free curvature of every row.",
        "",
        "| file | plant | try |",
        "|---|---|---|",
        "| seed_eq4.csv | the packaged Eq. (4) (eta 1.0065, mu_inn 0.26, mu_poly 0.70) | "
        "`coast model fit seed_eq4.csv --free mu_inn,mu_poly --set mu_inn=0.1 --out fitted.toml`; "
        "`coast discrepancy seed_eq4.csv --base seed-eq1 --report diag/` (names the friction) |",
        "| seed_eq4_compliance.csv | Eq. (4) + low_stroke_compliance (compliance_mm 0.15, "
        "kappa_0_per_m 3) | `coast discrepancy seed_eq4_compliance.csv --base seed-eq4` (names "
        "what Eq. (4) misses) |",
        "",
    ]
    from . import finish_samples

    return finish_samples(out, written, lines)


def main(argv: list[str] | None = None) -> int:
    """``python -m coast_vision.sim.plant OUT_DIR``: write the samples (:func:`write_samples`)."""
    from . import samples_main

    return samples_main("plant", write_samples, argv)


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
