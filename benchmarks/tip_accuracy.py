"""Accuracy of coast_vision.tip.measure_tip on seeded rendered frames (issue 4, section 5).

    python benchmarks/tip_accuracy.py [--n 60] [--seed 0]

Frames span kappa 2-40 1/m (log-uniform), X_b 20-75 mm, mm/px 0.03-0.1, noise 0.5-5 grey levels,
blur 0.6-2 px, both bending directions, headings within +-20 deg; every fourth frame has a ruler,
every fifth clutter. Each frame is measured with and without ``bending_length_mm``.

Targets (per frame, tolerance = max(absolute, relative * kappa)):
    median |kappa error| <= max(0.1 1/m, 1 %)      -> median of |err| / tol_50 <= 1
    95th percentile      <= max(0.3 1/m, 3 %)      -> 95th pct of |err| / tol_95 <= 1
    coverage: share of frames with |err| <= kappa_std ("cov1") and <= 1.96 kappa_std ("cov1.96");
    the brief asks that kappa_std covers the error in about 95 % of frames. The errors are
    heavy-tailed relative to the fit's standard error (a few frames carry systematic errors from
    shadow, blur and lighting), so kappa_std (fit error, inflated for correlated residuals and the
    junction's uncertainty, plus floors 0.02 1/m and 0.3 %) reaches ~95 % already at 1 sigma.
    stroke ramp (the bundled sample sequence, rendered afresh): RMSE <= 0.2 1/m
"""

from __future__ import annotations

import argparse
import math
import sys
import time

import cv2
import numpy as np

from coast_vision.errors import CoastError
from coast_vision.sim import camera
from coast_vision.tip import TipSettings, measure_tip


def cases(n: int, seed: int) -> list[dict]:
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        out.append(
            dict(
                kappa_per_m=float(np.exp(rng.uniform(np.log(2.0), np.log(40.0)))),
                x_b_mm=float(rng.uniform(20, 75)),
                mm_per_px=float(rng.uniform(0.03, 0.1)),
                seed=int(seed * 1000 + i),
                noise=float(rng.uniform(0.5, 5.0)),
                blur=float(rng.uniform(0.6, 2.0)),
                direction=int(rng.choice([-1, 1])),
                heading_deg=float(rng.uniform(-20, 20)),
                ruler=bool(i % 4 == 0),
                clutter=int(8 if i % 5 == 0 else 0),
            )
        )
    return out


def summarise(name: str, k: np.ndarray, err: np.ndarray, std: np.ndarray) -> dict:
    tol50 = np.maximum(0.1, 0.01 * np.abs(k))
    tol95 = np.maximum(0.3, 0.03 * np.abs(k))
    ok = np.isfinite(err)
    e, s = np.abs(err[ok]), std[ok]
    row = {
        "name": name,
        "n": int(ok.sum()),
        "failed": int((~ok).sum()),
        "median_abs": float(np.median(e)),
        "p95_abs": float(np.percentile(e, 95)),
        "median_ratio": float(np.median(e / tol50[ok])),
        "p95_ratio": float(np.percentile(e / tol95[ok], 95)),
        "median_rel_pct": float(np.median(e / np.abs(k[ok])) * 100),
        "cover_196": float(np.mean(e <= 1.96 * s)),
        "cover_1": float(np.mean(e <= s)),
    }
    row["pass"] = row["median_ratio"] <= 1 and row["p95_ratio"] <= 1 and row["failed"] == 0
    return row


def ramp_rmse() -> tuple[float, int]:
    errs = []
    for row in camera.ramp_truth():
        img, _ = camera.ramp_render(row["frame"], row["kappa_per_m"])
        m = measure_tip(img, mm_per_px=camera.RAMP["mm_per_px"])
        errs.append(m.kappa_per_m - row["kappa_per_m"])
    return float(np.sqrt(np.mean(np.square(errs)))), len(errs)


ROBUSTNESS = {
    "shadow touching": dict(shadow=0.3, shadow_offset_mm=0.4),
    "strong specular": dict(specular=0.8),
    "25 clutter items": dict(clutter=25),
    "ruler": dict(ruler=True),
    "blur 3 px": dict(blur=3.0),
    "noise 8": dict(noise=8.0),
    "any heading": dict(),
    "bright wire": dict(polarity="bright"),
    "precurved base": dict(precurvature_per_m=1.5),
    "2 mm straight": dict(straight_length_mm=2.0),
}


def robustness(seed: int, n: int = 10) -> None:
    """Harder conditions than the main table (change-point junction), 10 frames each."""
    rng = np.random.default_rng(seed + 7)
    print("harder conditions (change point; share of frames within max(0.3, 3 %)):")
    print(f"  {'condition':<18}{'n':>4}{'fail':>5}{'within':>8}{'med|err|/tol':>14}{'max':>7}")
    for name, opt in ROBUSTNESS.items():
        ratios, fails = [], 0
        for i in range(n):
            k = float(np.exp(rng.uniform(np.log(2), np.log(40))))
            c = dict(
                kappa_per_m=k,
                x_b_mm=float(rng.uniform(20, 75)),
                mm_per_px=float(rng.uniform(0.03, 0.1)),
                seed=int(seed * 1000 + 500 + i),
                heading_deg=float(
                    rng.uniform(-180, 180) if name == "any heading" else rng.uniform(-20, 20)
                ),
                direction=int(rng.choice([-1, 1])),
                **opt,
            )
            img, truth = camera.render(**c)
            st = TipSettings(notch_side=truth["notch_side"], polarity=opt.get("polarity", "dark"))
            try:
                m = measure_tip(img, mm_per_px=c["mm_per_px"], settings=st)
                ratios.append(abs(m.kappa_per_m - k) / max(0.3, 0.03 * k))
            except CoastError:
                fails += 1
        r = np.array(ratios) if ratios else np.array([np.inf])
        print(
            f"  {name:<18}{n:>4}{fails:>5}{np.mean(r <= 1):>8.2f}{np.median(r):>14.3f}"
            f"{r.max():>7.2f}"
        )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=60)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--no-robustness",
        dest="robustness",
        action="store_false",
        help="skip the harder-condition table",
    )
    args = ap.parse_args(argv)
    print(f"cv2.getNumThreads() = {cv2.getNumThreads()}")
    cs = cases(args.n, args.seed)
    res = {None: [], "X_b": []}
    t0 = time.perf_counter()
    worst = []
    in_view = truth_in_view = 0
    jerr: list[float] = []
    for c in cs:
        img, truth = camera.render(**c)
        st = TipSettings(notch_side=truth["notch_side"])
        for key in res:
            try:
                m = measure_tip(
                    img,
                    mm_per_px=c["mm_per_px"],
                    settings=st,
                    bending_length_mm=c["x_b_mm"] if key else None,
                )
                res[key].append(
                    (c["kappa_per_m"], m.kappa_per_m - c["kappa_per_m"], m.kappa_std_per_m)
                )
                if key is None:
                    jerr.append(
                        float(np.hypot(*(np.array(m.junction_px) - truth["junction_px"])))
                        * c["mm_per_px"]
                    )
                    in_view += int(m.tip_in_view)
                    truth_in_view += int(truth["tip_in_view"])
                worst.append(
                    (
                        abs(m.kappa_per_m - c["kappa_per_m"]) / max(0.3, 0.03 * c["kappa_per_m"]),
                        key,
                        c,
                        m.kappa_per_m,
                        m.kappa_std_per_m,
                    )
                )
            except CoastError as exc:
                res[key].append((c["kappa_per_m"], math.nan, math.nan))
                print(f"  failed ({key}): {c}: {exc}", file=sys.stderr)
    dt = time.perf_counter() - t0
    print(
        f"{len(cs)} frames rendered and measured twice in {dt:.1f} s; tip in view in "
        f"{truth_in_view} (measured: {in_view}); with the tip out of view, bending_length_mm "
        "cannot place the junction and the change point is used"
    )
    hdr = (
        f"{'junction':<16}{'n':>4}{'fail':>5}{'med|err|':>10}{'p95|err|':>10}{'med/tol':>9}"
        f"{'p95/tol':>9}{'med rel%':>9}{'cov1.96':>9}{'cov1':>7}  pass"
    )
    print(hdr)
    print("-" * len(hdr))
    for key, name in ((None, "change-point"), ("X_b", "bending_length")):
        arr = np.array(res[key], float)
        r = summarise(name, arr[:, 0], arr[:, 1], arr[:, 2])
        print(
            f"{r['name']:<16}{r['n']:>4}{r['failed']:>5}{r['median_abs']:>10.4f}{r['p95_abs']:>10.4f}"
            f"{r['median_ratio']:>9.3f}{r['p95_ratio']:>9.3f}{r['median_rel_pct']:>9.3f}"
            f"{r['cover_196']:>9.2f}{r['cover_1']:>7.2f}  {'yes' if r['pass'] else 'NO'}"
        )
    print(
        f"change-point junction position error: median {np.median(jerr):.3f} mm, "
        f"95th percentile {np.percentile(jerr, 95):.3f} mm, max {np.max(jerr):.3f} mm"
    )
    worst.sort(key=lambda w: -w[0])
    print("worst frames (|err| / max(0.3, 3 %)):")
    for w, key, c, k, s in worst[:5]:
        print(
            f"  {w:6.2f}  junction={'X_b' if key else 'cp '} kappa={c['kappa_per_m']:.2f} "
            f"meas={k:.3f}+-{s:.3f} X_b={c['x_b_mm']:.1f} mm/px={c['mm_per_px']:.3f} "
            f"noise={c['noise']:.1f} blur={c['blur']:.1f} seed={c['seed']}"
        )
    if args.robustness:
        robustness(args.seed)
    rmse, n = ramp_rmse()
    print(
        f"stroke ramp: {n} frames, kappa RMSE = {rmse:.4f} 1/m (target <= 0.2): "
        f"{'yes' if rmse <= 0.2 else 'NO'}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
