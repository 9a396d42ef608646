"""Speed of the vectorised inverse ``coast_vision.model.curvature`` (issue 5, section 4).

Target: ``curvature`` on 100,000 points in under 1 s on one core. Single-threaded BLAS/OpenMP is
set before numpy loads, so the figure is per core. Same-run baselines:

* the forward model ``tendon_stroke`` on the same 100,000 points (the inverse needs a handful
  of forward evaluations, so the ratio inverse / forward is the iteration cost);
* a Python loop of ``scipy.optimize.brentq`` root finds, one per point, timed on 1,000 points
  and scaled to 100,000 (what the inverse must not be).

Prints medians over repeats and the round-trip error.

    python benchmarks/model_speed.py [--repeats 5] [--n 100000]
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402

import cv2  # noqa: E402
import numpy as np  # noqa: E402
from scipy.optimize import brentq  # noqa: E402

from coast_vision.model import (  # noqa: E402
    ModelParams,
    curvature,
    section_properties,
    tendon_stroke,
)


def _median_time(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--n", type=int, default=100_000)
    args = ap.parse_args()
    n_cv = cv2.getNumThreads()
    cv2.setNumThreads(1)
    print(
        f"cv2.getNumThreads() = {n_cv} (default), {cv2.getNumThreads()} (set; OpenCV is not "
        "used by the model); OMP/OPENBLAS threads = "
        f"{os.environ.get('OMP_NUM_THREADS')}/{os.environ.get('OPENBLAS_NUM_THREADS')}"
    )
    rng = np.random.default_rng(0)
    rows = []
    cases = [
        ("default (tangent+arc)", ModelParams()),
        ("kappa_pc = 2 1/m", ModelParams(kappa_pc_per_m=2.0)),
        ("york stroke model", ModelParams(stroke_model="york")),
    ]
    n = args.n
    for name, p in cases:
        k = rng.uniform(p.kappa_pc_per_m, 60.0, n)
        xb = rng.uniform(0.0, 75.0, n)
        xd = rng.uniform(0.0, 500.0, n)
        xt = tendon_stroke(k, xb, xd, p)
        t_fwd = _median_time(
            lambda p=p, k=k, xb=xb, xd=xd: tendon_stroke(k, xb, xd, p), args.repeats
        )
        t_inv = _median_time(
            lambda p=p, xt=xt, xb=xb, xd=xd: curvature(xt, xb, xd, p), args.repeats
        )
        err = float(np.max(np.abs(curvature(xt, xb, xd, p) - k)))
        rows.append((name, t_fwd, t_inv, err))
    # baseline: a Python loop of brentq root finds
    p = ModelParams()
    kmax = section_properties(p).kappa_max_per_m
    m = 1000
    k = rng.uniform(0.0, 60.0, m)
    xb = rng.uniform(0.0, 75.0, m)
    xd = rng.uniform(0.0, 500.0, m)
    xt = tendon_stroke(k, xb, xd, p)

    def loop():
        return [
            brentq(lambda kk, i=i: tendon_stroke(kk, xb[i], xd[i], p) - xt[i], 0.0, kmax, xtol=1e-9)
            for i in range(m)
        ]

    t_loop = _median_time(loop, max(1, args.repeats // 2)) * n / m

    print(
        f"\ncurvature() inverse on {n:,} random points (kappa 0-60 1/m, X_b 0-75 mm, "
        "X_d 0-500 mm); median of",
        args.repeats,
    )
    print(
        f"{'case':<24s} {'forward [s]':>12s} {'inverse [s]':>12s} {'inv/fwd':>8s} "
        f"{'max |err| [1/m]':>16s}"
    )
    for name, t_fwd, t_inv, err in rows:
        print(f"{name:<24s} {t_fwd:12.4f} {t_inv:12.4f} {t_inv / t_fwd:8.1f} {err:16.2e}")
    print(f"{'brentq loop (scaled)':<24s} {'':>12s} {t_loop:12.2f}")
    t_main = rows[0][2]
    print("\ncriterion                                     measured      target   result")
    print(
        f"{'inverse on 100k points, one core':<45s} {t_main:8.3f} s   < 1 s     "
        f"{'PASS' if t_main < 1.0 and n >= 100_000 else 'FAIL'}"
    )
    print(
        f"{'speed-up over a brentq loop (same run)':<45s} {t_loop / t_main:8.0f} x   > 10 x    "
        f"{'PASS' if t_loop / t_main > 10 else 'FAIL'}"
    )
    print(
        f"{'round-trip error':<45s} {max(r[3] for r in rows):8.1e}     < 1e-6    "
        f"{'PASS' if max(r[3] for r in rows) < 1e-6 else 'FAIL'}"
    )


if __name__ == "__main__":
    main()
