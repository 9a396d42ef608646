"""Accuracy of the wall stage on seeded rendered C-arm frames (issue 3, section 4).

    python benchmarks/path_accuracy.py [--n 60] [--seed 0] [--csv out.csv]

Renders ``n`` frames spanning delta 50-400 mm, theta 20-90 deg, a 20-60 mm, mm/px 0.15-0.4,
three noise levels, both turns, with and without a side branch and a guidewire (plus text, a
field of view, background and table edges), runs ``extract_path`` with the truth start point,
and prints one row per frame and the medians / 95th percentiles of the errors against the
targets: |delta| median <= 1 %, p95 <= 3 %; theta median <= 0.5 deg, p95 <= 1.5 deg; a median
<= 1 mm, p95 <= 2.5 mm; and no silent failure (a frame either raises or is within 3x the p95
bounds). A path that does not fit the frame is re-drawn (the renderer refuses it), which favours
small theta at large delta; the ranges actually covered are printed.
"""

from __future__ import annotations

import argparse
import math
import sys
import time

import cv2
import numpy as np

from coast_vision.errors import NoVesselFound
from coast_vision.sim.carm import render
from coast_vision.walls import extract_path

TARGETS = {"delta_pct": (1.0, 3.0), "theta_deg": (0.5, 1.5), "a_mm": (1.0, 2.5)}


def draw(i: int, rng: np.random.Generator) -> tuple[np.ndarray, dict]:
    """Frame i: stratified delta (log scale), the rest random; re-drawn until it fits."""
    lo, hi = math.log(50.0), math.log(400.0)
    for _ in range(500):
        u = (i % 10 + rng.uniform()) / 10.0
        delta = math.exp(lo + (hi - lo) * u)
        kw = dict(a_mm=float(rng.uniform(20, 60)), delta_mm=float(delta),
                  theta_deg=float(rng.uniform(20, 90)), turn=["left", "right"][i % 2],
                  mm_per_px=float(rng.uniform(0.15, 0.4)), seed=1000 + i, size_px=1024,
                  heading_deg=float(rng.uniform(-180, 180)), exit_mm=float(rng.uniform(20, 40)),
                  photons=float([600.0, 1500.0, 4000.0][i % 3]),
                  branch=bool((i // 2) % 2), guidewire=bool((i // 4) % 2),
                  table_edge=bool(i % 5 == 0), inverted=bool(i % 7 == 3),
                  require_in_view_mm=20.0)
        try:
            return render(**kw)
        except ValueError:
            continue
    raise RuntimeError("no path fits")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=60)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--csv", default=None)
    args = ap.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    print(f"OpenCV threads: {cv2.getNumThreads()}")
    hdr = (f"{'#':>3} {'turn':5} {'mm/px':>5} {'phot':>5} {'br':>2} {'gw':>2} {'a':>6} "
           f"{'delta':>7} {'theta':>6} | {'da mm':>6} {'dd %':>6} {'dth deg':>7} {'t ms':>5} note")
    print(hdr)
    print("-" * len(hdr))
    recs = []
    for i in range(args.n):
        img, t = draw(i, rng)
        o = t["options"]
        t0 = time.perf_counter()
        try:
            e = extract_path(img, mm_per_px=t["mm_per_px"], start_px=t["start_px"])
            dt = (time.perf_counter() - t0) * 1e3
            da = e.a_mm - t["a_mm"]
            dd = 100.0 * (e.delta_mm - t["delta_mm"]) / t["delta_mm"]
            dth = e.theta_deg - t["theta_deg"]
            note = "" if e.turn == t["turn"] else "WRONG TURN"
            recs.append(dict(ok=True, da=da, dd=dd, dth=dth, turn_ok=e.turn == t["turn"], t=t,
                             za=da / max(e.a_std_mm, 1e-9),
                             zd=(e.delta_mm - t["delta_mm"]) / max(e.delta_std_mm, 1e-9),
                             zt=dth / max(e.theta_std_deg, 1e-9), cut=e.bend_cut))
        except NoVesselFound as exc:
            dt = (time.perf_counter() - t0) * 1e3
            da = dd = dth = math.nan
            note = f"raised: {exc}"[:70]
            recs.append(dict(ok=False, t=t, msg=str(exc)))
        print(f"{i:3d} {t['turn']:5} {t['mm_per_px']:5.3f} {o['photons']:5.0f} "
              f"{int(o['branch']):2d} {int(o['guidewire']):2d} {t['a_mm']:6.1f} "
              f"{t['delta_mm']:7.1f} {t['theta_deg']:6.1f} | {da:6.2f} {dd:6.2f} {dth:7.2f} "
              f"{dt:5.0f} {note}")
    ok = [r for r in recs if r["ok"]]
    n_raise = len(recs) - len(ok)
    ts = [r["t"] for r in recs]
    print()
    print(f"frames {len(recs)}, results {len(ok)}, raised {n_raise}")
    print("covered: delta {:.0f}-{:.0f} mm, theta {:.1f}-{:.1f} deg, a {:.1f}-{:.1f} mm, "
          "mm/px {:.3f}-{:.3f}".format(
              min(t["delta_mm"] for t in ts), max(t["delta_mm"] for t in ts),
              min(t["theta_deg"] for t in ts), max(t["theta_deg"] for t in ts),
              min(t["a_mm"] for t in ts), max(t["a_mm"] for t in ts),
              min(t["mm_per_px"] for t in ts), max(t["mm_per_px"] for t in ts)))
    all_ok = True
    print(f"{'error':14} {'median':>8} {'p95':>8} {'target med':>11} {'target p95':>11}  pass")
    errs = {"delta_pct": np.abs([r["dd"] for r in ok]), "theta_deg": np.abs([r["dth"] for r in ok]),
            "a_mm": np.abs([r["da"] for r in ok])}
    for key, v in errs.items():
        med, p95 = (float(np.median(v)), float(np.percentile(v, 95))) if v.size else (math.nan,) * 2
        tm, tp = TARGETS[key]
        p = med <= tm and p95 <= tp
        all_ok &= p
        print(f"{key:14} {med:8.3f} {p95:8.3f} {tm:11.2f} {tp:11.2f}  {'yes' if p else 'NO'}")
    print("stated standard errors vs actual errors (|error| / std; about 0.67 median and 2 p95 "
          "if the stds are right):")
    for key, name in (("zd", "delta"), ("zt", "theta"), ("za", "a")):
        z = np.abs([r[key] for r in ok])
        print(f"  {name:6} median {np.median(z):6.2f}  p95 {np.percentile(z, 95):6.2f}")
    silent = [i for i, r in enumerate(recs) if r["ok"] and (
        abs(r["dd"]) > 3 * TARGETS["delta_pct"][1] or abs(r["dth"]) > 3 * TARGETS["theta_deg"][1]
        or abs(r["da"]) > 3 * TARGETS["a_mm"][1] or not r["turn_ok"])]
    print(f"silent failures (a result beyond 3x the p95 bounds or the wrong turn): {len(silent)}"
          + (f" frames {silent}" if silent else ""))
    all_ok &= not silent
    print(f"raised (said it could not): {n_raise} of {len(recs)}; theta said to be a lower bound "
          f"(bend_cut: the bend runs off the view): {sum(r['cut'] for r in ok)}")
    if args.csv:
        import csv

        with open(args.csv, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["i", "a_mm", "delta_mm", "theta_deg", "mm_per_px", "ok", "da_mm",
                        "ddelta_pct", "dtheta_deg"])
            for i, r in enumerate(recs):
                t = r["t"]
                w.writerow([i, t["a_mm"], t["delta_mm"], t["theta_deg"], t["mm_per_px"], r["ok"],
                            r.get("da"), r.get("dd"), r.get("dth")])
    print("ALL TARGETS MET" if all_ok else "TARGETS NOT ALL MET")
    return 0 if all_ok else 1


if __name__ == "__main__":
    sys.exit(main())
