"""Benchmark of the discrepancy workflow on randomized plants with hidden effects.

Run: ``python benchmarks/discrepancy_bench.py [--cases-per-effect 3] [--seed 0]``

Cases (the seed's design: X_b 30/40/50/60 mm, X_d 200/250 mm, stroke sweeps up and down,
208 points; noise drawn uniformly in 0.1-0.5 1/m; effect sizes from
``coast_vision.sim.plant.RANDOM_RANGES``):

* every single effect, ``--cases-per-effect`` draws each;
* pairs that are not confounded on this design (notch/path/proximal friction share X_b-only or
  constant signatures, so pairs among them are left out);
* plants with no extra effect.

Targets (issue 7): hidden effect named first in >= 95 % of single-effect cases, both named in
>= 90 % of pairs, nothing added in >= 95 % of no-effect cases, final RMSE <= 1.2 x noise, and a
200-point data set diagnosed in < 30 s on one core (BLAS and OpenCV threads are pinned to 1).
The timing is also given as a ratio to a baseline measured in the same run: one exact
(bisection) inverse of the base model at all points of the data set.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import argparse  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from coast_vision.discrepancy import diagnose  # noqa: E402
from coast_vision.effects import EffectModel, OperatingPoints, get_effect  # noqa: E402
from coast_vision.sim.plant import RANDOM_RANGES, plant_params, random_effect, simulate  # noqa: E402

#: Weak cases (--extended): effect sizes at these fractions of the lower end of RANDOM_RANGES.
WEAK = (0.1, 0.25, 0.5)

PAIRS = [
    ("spool_friction", "notch_friction"),
    ("spool_friction", "path_friction"),
    ("spool_friction", "tendon_slack"),
    ("spool_friction", "hysteresis"),
    ("spool_friction", "precurvature"),
    ("spool_friction", "low_stroke_compliance"),
    ("notch_friction", "hysteresis"),
    ("notch_friction", "tendon_slack"),
    ("path_friction", "hysteresis"),
    ("precurvature", "hysteresis"),
    ("tendon_slack", "hysteresis"),
    ("precurvature", "notch_friction"),
]


def _fmt_params(eff: dict) -> str:
    return (
        "; ".join(
            f"{n}(" + ", ".join(f"{k}={v:.6g}" for k, v in p.items()) + ")" for n, p in eff.items()
        )
        or "-"
    )


def seed_story(out_dir: str, *, noise_per_m: float = 0.3, seed: int = 7) -> None:
    """Write docs/seed_story_*.png and print the tables of docs/seed_story.md.

    Act 1: base Eq. (1) against data from the full Eq. (4) plant (the packaged friction values).
    Act 2: base Eq. (4) against an Eq. (4) plant with the seed's low-stroke non-linearity.
    """
    from pathlib import Path

    from coast_vision.discrepancy import report_markdown
    from coast_vision.plots.discrepancy import plot_model_vs_data, plot_residuals, plot_rmse_steps

    out = Path(out_dir)
    acts = [
        (
            "eq1_vs_eq4",
            "seed-eq1",
            None,
            "Act 1: base Eq. (1) against data from the full Eq. (4) plant",
        ),
        (
            "eq4_vs_compliance",
            "seed-eq4",
            {"low_stroke_compliance": {"compliance_mm": 0.15, "kappa_0_per_m": 3.0}},
            "Act 2: base Eq. (4) against Eq. (4) data with a low-stroke compliance",
        ),
    ]
    for tag, base, eff, title in acts:
        pd = simulate(eff, base="seed-eq4", noise_per_m=noise_per_m, seed=seed)
        t0 = time.perf_counter()
        rep = diagnose(pd.measurements, base=base)
        dt = time.perf_counter() - t0
        plot_residuals(rep, out / f"seed_story_{tag}_residuals.png", title=f"{title}: residuals")
        plot_model_vs_data(
            rep, out / f"seed_story_{tag}_model_vs_data.png", title=f"{title}: model against data"
        )
        plot_rmse_steps(rep, out / f"seed_story_{tag}_rmse.png", title=f"{title}: RMSE per group")
        print(f"<!-- {tag}: plant truth {pd.truth}; diagnosis {dt:.2f} s -->")
        print(report_markdown(rep))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument(
        "--seed-story",
        metavar="DIR",
        default=None,
        help="write the seed-story figures to DIR, print its tables, and exit",
    )
    ap.add_argument("--cases-per-effect", type=int, default=3)
    ap.add_argument("--no-effect-cases", type=int, default=8)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--extended",
        action="store_true",
        help="also run Eq. (4)-base cases and weak effects (at the detection limit; no target)",
    )
    args = ap.parse_args(argv)
    cv2.setNumThreads(1)
    if args.seed_story:
        seed_story(args.seed_story)
        return 0
    rng = np.random.default_rng(args.seed)

    cases = []
    for name in RANDOM_RANGES:
        for _ in range(args.cases_per_effect):
            cases.append(("single", {name: random_effect(name, rng)}))
    for a, b in PAIRS:
        cases.append(("pair", {a: random_effect(a, rng), b: random_effect(b, rng)}))
    for _ in range(args.no_effect_cases):
        cases.append(("none", {}))
    if args.extended:
        # beyond the targets: the base Eq. (4) with its friction refitted, and weak effects
        for name in ("precurvature", "tendon_slack", "hysteresis", "low_stroke_compliance"):
            for _ in range(2):
                cases.append(("eq4", {name: random_effect(name, rng)}))
        for frac_size in WEAK:
            for name in RANDOM_RANGES:
                eff = random_effect(name, rng)
                weak = {}
                for key, val in eff.items():
                    par = next(p for p in get_effect(name).parameters if p.name == key)
                    lo = RANDOM_RANGES[name][key][0]
                    weak[key] = (
                        val
                        if key == "kappa_0_per_m"
                        else par.neutral + frac_size * (lo - par.neutral)
                    )
                cases.append((f"weak{frac_size:g}", {name: weak}))

    # baseline: one exact inverse of the base model over a data set of the same size
    params = plant_params("seed-eq1")
    probe = simulate(None, noise_per_m=0.3, seed=0).measurements
    pts = OperatingPoints.build(probe.x_b_mm, probe.x_d_mm, probe.direction, params)
    em = EffectModel.create(params)
    t0 = time.perf_counter()
    for _ in range(20):
        em.curvature(probe.x_t_mm, pts)
    t_base = (time.perf_counter() - t0) / 20

    print(
        f"cv2.getNumThreads() = {cv2.getNumThreads()}; "
        f"OMP_NUM_THREADS = {os.environ['OMP_NUM_THREADS']}"
    )
    print(f"baseline: exact inverse of {probe.n} points = {t_base * 1e3:.2f} ms")
    print()
    head = (
        f"{'#':>3} {'kind':8} {'noise':>5} {'n':>4} {'before':>7} {'after':>6} "
        f"{'after/noise':>11} {'t [s]':>6} {'ok':3}  hidden -> added"
    )
    print(head)
    print("-" * len(head))
    rows = []
    for i, (kind, eff) in enumerate(cases):
        noise = float(rng.uniform(0.1, 0.5))
        base = "seed-eq4" if kind == "eq4" else "seed-eq1"
        pd = simulate(eff, base=base, noise_per_m=noise, seed=1000 + i)
        t0 = time.perf_counter()
        rep = diagnose(pd.measurements, base=base)
        dt = time.perf_counter() - t0
        added = rep.effects_added
        hidden = tuple(eff)
        if kind in ("single", "eq4") or kind.startswith("weak"):
            ok = added[:1] == hidden
        elif kind == "pair":
            ok = set(hidden) <= set(added)
        else:
            ok = added == ()
        ratio = rep.rmse_after_per_m / noise
        rows.append((i, kind, eff, noise, rep, dt, ok, ratio))
        print(
            f"{i:>3} {kind:8} {noise:5.2f} {rep.n_points:>4} {rep.rmse_before_per_m:7.2f} "
            f"{rep.rmse_after_per_m:6.3f} {ratio:11.2f} {dt:6.2f} {'yes' if ok else 'NO':3}  "
            f"{'+'.join(hidden) or '-'} -> {'+'.join(added) or '-'}"
        )

    def frac(kind):
        sel = [r for r in rows if r[1] == kind]
        return sum(r[6] for r in sel), len(sel)

    print()
    print("summary")
    targets = {"single": 0.95, "pair": 0.90, "none": 0.95}
    labels = {
        "single": "hidden effect named first (single)",
        "pair": "both effects named (pairs)",
        "none": "nothing added (no effect)",
    }
    for kind in ("single", "pair", "none"):
        k, n = frac(kind)
        status = "met" if k / n >= targets[kind] else "NOT met"
        print(
            f"  {labels[kind]:40s} {k}/{n} = {100 * k / n:5.1f} %  "
            f"(target {100 * targets[kind]:.0f} %: {status})"
        )
    extra = [("eq4", "named first, base Eq. (4) refitted")]
    extra += [(f"weak{w:g}", f"named first, size {w:g} x range low end") for w in WEAK]
    for kind, label in extra:
        k, n = frac(kind)
        if n:
            sel = [r for r in rows if r[1] == kind]
            snr = statistics.median(r[4].rmse_before_per_m / r[3] for r in sel)
            print(
                f"  {label:40s} {k}/{n} = {100 * k / n:5.1f} %  (no target; --extended; median "
                f"RMSE before / noise {snr:.2f})"
            )
    main_rows = [r for r in rows if r[1] in ("single", "pair", "none")]
    ratios = [r[7] for r in main_rows]
    n_ok = sum(x <= 1.2 for x in ratios)
    print(
        f"  {'final RMSE <= 1.2 x noise':40s} {n_ok}/{len(main_rows)} cases; median ratio "
        f"{statistics.median(ratios):.2f}, max {max(ratios):.2f}"
    )
    times = [r[5] for r in rows]
    print(
        f"  {'time per 208-point diagnosis':40s} median {statistics.median(times):.2f} s, max "
        f"{max(times):.2f} s (target < 30 s: {'met' if max(times) < 30 else 'NOT met'}); "
        f"median = {statistics.median(times) / t_base:.0f} x the baseline inverse"
    )
    noise_err = [abs(r[4].noise_per_m / r[3] - 1) for r in rows]
    print(
        f"  {'noise estimate (scatter within sweeps)':40s} median |error| "
        f"{100 * statistics.median(noise_err):.1f} %, max {100 * max(noise_err):.1f} %"
    )

    misses = [r for r in rows if not r[6] or r[7] > 1.2]
    print()
    print(f"cases it got wrong ({len(misses)}), and why")
    for i, kind, eff, noise, rep, _dt, _ok, ratio in misses:
        print(f"  #{i} {kind}: hidden {_fmt_params(eff)}; noise {noise:.2f} 1/m")
        print(
            f"     RMSE before {rep.rmse_before_per_m:.3f} "
            f"({rep.rmse_before_per_m / noise:.2f} x noise);"
            f" added {list(rep.effects_added)}; RMSE after {rep.rmse_after_per_m:.3f}"
            f" ({ratio:.2f} x noise)"
        )
        for st in rep.steps:
            top = ", ".join(f"{c.effect} {c.cv_rmse_per_m:.3f}" for c in st.candidates[:3])
            print(
                f"     step {st.effect}: CV {st.cv_rmse_per_m:.3f}, "
                f"dBIC {st.delta_bic:.1f}; top CV: {top}"
            )
        if not rep.steps:
            print(
                "     no step passed the threshold "
                f"({rep.threshold_cv_per_m:.3f} 1/m on the CV RMSE, BIC drop > 10)"
            )
        for c in rep.confounded:
            print(f"     confounded {' / '.join(c.effects)}: {c.reason}")
        for note in rep.notes:
            print(f"     note: {note}")
        print(
            f"     noise estimated {rep.noise_per_m:.3f} ({rep.noise_source}) vs true {noise:.3f}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
