"""Timings of the planner and of `coast demo` (standalone: python benchmarks/plan_bench.py).

Prints a table of medians. Baselines measured in the same run:
* plan_ftl against one vectorised model.tendon_stroke call over the same number of rows (the
  least a planner that checks every row against the model must do);
* `coast demo` in a fresh interpreter against the time to start Python and import the CLI
  (`python -c "import coast_vision.cli.main"`); the issue's target is an absolute 10 s.
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

from coast_vision import model
from coast_vision.pipeline import run_demo
from coast_vision.planner import Arc, Straight, plan_ftl, simulate_plan
from coast_vision.planner import Path as PlanPath


def median_time(fn, n: int) -> float:
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    print(f"OpenCV threads: {cv2.getNumThreads()}   python {sys.version.split()[0]}")
    mech = model.load_mechanism()
    seed = PlanPath.from_params(40, 159.6, 40.45, "left")
    multi = PlanPath(
        (
            Straight(20),
            Arc(100, 30, "left"),
            Straight(30),
            Arc(60, 60, "left"),
            Straight(10),
            Arc(200, 20, "left"),
        )
    )
    rows = []
    for name, path in (("seed path {40, 159.6, 40.45}", seed), ("3 bends", multi)):
        plan = plan_ftl(path, mech)
        t_plan = median_time(lambda p=path: plan_ftl(p, mech), 7)
        k = np.full(plan.n, 6.0)
        t_base = median_time(
            lambda k=k, p=plan: model.tendon_stroke(k, p.x_b_mm, p.x_d_mm, mech.params), 7
        )
        t_sim = median_time(lambda p=plan: simulate_plan(p, body="conforming"), 7)
        rows.append((f"plan_ftl, {name}", plan.n, t_plan, t_base, t_plan / t_base))
        rows.append((f"simulate_plan, {name}", plan.n, t_sim, t_base, t_sim / t_base))
    with tempfile.TemporaryDirectory() as tmp:
        t_demo_in = median_time(lambda: run_demo(Path(tmp) / "in"), 3)
        coast = [sys.executable, "-m", "coast_vision.cli.main"]

        def demo_sub():
            subprocess.run(
                [*coast, "demo", "--out", str(Path(tmp) / "sub")], check=True, capture_output=True
            )

        def import_only():
            subprocess.run(
                [sys.executable, "-c", "import coast_vision.cli.main"],
                check=True,
                capture_output=True,
            )

        t_demo_sub = median_time(demo_sub, 3)
        t_import = median_time(import_only, 3)
    print()
    print(f"{'what':<44} {'rows':>6} {'median s':>10} {'baseline s':>11} {'ratio':>8}")
    for name, n, t, b, r in rows:
        print(f"{name:<44} {n:>6} {t:>10.4f} {b:>11.5f} {r:>8.1f}")
    print(f"{'run_demo (in process)':<44} {'':>6} {t_demo_in:>10.3f} {'':>11} {'':>8}")
    print(
        f"{'coast demo (fresh interpreter)':<44} {'':>6} {t_demo_sub:>10.3f} {t_import:>11.3f} "
        f"{t_demo_sub / t_import:>8.1f}"
    )
    verdict = "reached" if t_demo_sub < 10.0 else "NOT reached"
    print(
        f"\ntarget: coast demo < 10 s -> {t_demo_sub:.2f} s, {verdict} "
        f"(baseline = python start + import of the CLI)"
    )


if __name__ == "__main__":
    main()
