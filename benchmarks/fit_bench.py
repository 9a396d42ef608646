"""Microseconds per circle fit for each method at N = 100, 1000, 10000 points.

Target (issue 2): on one core, "hyper" <= 100 us and "geometric" <= 1 ms at N = 1000.
Runs single-threaded BLAS (set before numpy loads) so the figure is per core. Prints the median
over repeats of a 60-degree noisy arc, and, as a same-run baseline, the time of one
``np.linalg.svd`` of the N x 4 design matrix.

    python benchmarks/fit_bench.py [--repeats 7]
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from coast_vision.fitting import CIRCLE_METHODS, fit_circle  # noqa: E402


def _time_us(fn, repeats: int) -> float:
    # calibrate an inner loop of about 20 ms, report the median over repeats
    n = 1
    while True:
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        dt = time.perf_counter() - t0
        if dt > 0.02:
            break
        n *= 2
    samples = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        samples.append((time.perf_counter() - t0) / n * 1e6)
    return statistics.median(samples)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()
    rng = np.random.default_rng(2024)
    sizes = (100, 1000, 10000)
    rows = []
    for n in sizes:
        t = rng.uniform(0, np.pi / 3, n)
        pts = np.column_stack([500 + 200 * np.cos(t), 300 + 200 * np.sin(t)])
        pts += rng.normal(0, 1.0, pts.shape)
        z = np.column_stack([(pts**2).sum(1), pts, np.ones(n)])
        base = _time_us(lambda z=z: np.linalg.svd(z, full_matrices=False), args.repeats)
        row = {"N": n, "svd baseline": base}
        for m in CIRCLE_METHODS:
            row[m] = _time_us(lambda m=m, pts=pts: fit_circle(pts, method=m), args.repeats)
        rows.append(row)
    cols = ["N", "svd baseline", *CIRCLE_METHODS]
    print(f"circle fit, microseconds per fit (median of {args.repeats} repeats, 1 BLAS thread)")
    print(" | ".join(f"{c:>12}" for c in cols))
    for row in rows:
        print(" | ".join(f"{row[c]:>12.1f}" if c != "N" else f"{row[c]:>12d}" for c in cols))
    r1000 = next(r for r in rows if r["N"] == 1000)
    print()
    for m, target in (("hyper", 100.0), ("geometric", 1000.0)):
        ok = "PASS" if r1000[m] <= target else "FAIL"
        print(f"target {m} <= {target:.0f} us at N=1000: {r1000[m]:.1f} us  {ok}")


if __name__ == "__main__":
    main()
