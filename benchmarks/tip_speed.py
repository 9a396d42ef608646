"""Speed of coast_vision.tip.measure_tip against cv2.GaussianBlur + cv2.Canny (issue 4, section 5).

    python benchmarks/tip_speed.py [--repeat 15]

For several in-memory 1440 x 1080 rendered frames, the median time of measure_tip is compared with
the median time of ``cv2.Canny(cv2.GaussianBlur(frame, (5, 5), 1.4), 50, 150)`` on the same frame,
measured in the same run (interleaved). Target: ratio <= 6.
"""

from __future__ import annotations

import argparse
import time

import cv2
import numpy as np

from coast_vision.sim import camera
from coast_vision.tip import TipSettings, measure_tip

FRAMES = [
    dict(kappa_per_m=10.0, x_b_mm=50.0, mm_per_px=0.06, seed=1),
    dict(kappa_per_m=30.0, x_b_mm=40.0, mm_per_px=0.03, seed=2, direction=-1, heading_deg=10.0),
    dict(kappa_per_m=3.0, x_b_mm=70.0, mm_per_px=0.1, seed=3, ruler=True, clutter=8),
    dict(kappa_per_m=20.0, x_b_mm=75.0, mm_per_px=0.045, seed=4, noise=4.0, blur=1.5),
]


def baseline(img: np.ndarray) -> np.ndarray:
    return cv2.Canny(cv2.GaussianBlur(img, (5, 5), 1.4), 50, 150)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=15)
    args = ap.parse_args(argv)
    print(f"cv2.getNumThreads() = {cv2.getNumThreads()}")
    print(f"{'frame':<46}{'tip ms':>9}{'blur+canny ms':>15}{'ratio':>8}  <= 6")
    ratios = []
    for spec in FRAMES:
        img, truth = camera.render(**spec)
        st = TipSettings(notch_side=truth["notch_side"])
        measure_tip(img, mm_per_px=spec["mm_per_px"], settings=st)  # warm up
        baseline(img)
        t_tip, t_base = [], []
        for _ in range(args.repeat):
            t = time.perf_counter()
            baseline(img)
            t_base.append(time.perf_counter() - t)
            t = time.perf_counter()
            measure_tip(img, mm_per_px=spec["mm_per_px"], settings=st)
            t_tip.append(time.perf_counter() - t)
        a, b = float(np.median(t_tip)) * 1e3, float(np.median(t_base)) * 1e3
        ratios.append(a / b)
        name = f"k={spec['kappa_per_m']:g} X_b={spec['x_b_mm']:g} mm/px={spec['mm_per_px']:g}"
        print(f"{name:<46}{a:>9.2f}{b:>15.2f}{a / b:>8.2f}  {'yes' if a / b <= 6 else 'NO'}")
    print(
        f"median ratio {np.median(ratios):.2f}, worst {max(ratios):.2f} (target <= 6): "
        f"{'yes' if max(ratios) <= 6 else 'NO'}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
