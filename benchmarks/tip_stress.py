"""How the tip stage fares on random cluttered frames (no target; issue 4's figures are
``tip_accuracy.py``'s).

    python benchmarks/tip_stress.py [--seeds 3 4] [--n 300] [--join-gap-mm 10] [--list]

Frames of :func:`coast_vision.sim.camera.cluttered_sweep` (any heading and curvature, both
polarities, blobs, scratches, rulers, uneven lighting), each measured with
``TipSettings(notch_side, polarity)`` as the renderer drew it and no ``base_px``. A reading is
"ok" within 3 of its stated standard errors + 0.3 1/m, else "wrong"; "flipped" is a wrong one
of the wrong sign by more than 3 of its standard errors (the base taken for the tip);
"base said" counts the readings that carry
a warning that which end is the base may be wrong (guessed from the wire's shape, or a blocked
end that may be a blob over the tip), "no junction said" those that carry a
warning that no junction was found, with the tip's end not found (the bend may be beyond the
image or hidden) or in view (the wire in view fitted whole, a straight part with it); "wrong
unsaid" the wrong readings with neither.
``--join-gap-mm 0`` measures as the stage did before it joined a wire's pieces across
occluders.
"""

from __future__ import annotations

import argparse
import sys
import time
from typing import NamedTuple

import cv2

from coast_vision.errors import CoastError
from coast_vision.sim import camera
from coast_vision.tip import TipSettings, measure_tip


class Row(NamedTuple):
    frame: int
    cls: str  # ok, wrong, raised
    kappa_true: float
    kappa: float | None
    base_said: bool
    junction_said: bool
    kappa_std: float | None


def sweep(seed: int, n: int, join_gap_mm: float) -> list[Row]:
    rows = []
    for i, c in enumerate(camera.cluttered_sweep(seed, n)):
        img, tr = camera.render(**c)
        st = TipSettings(notch_side=tr["notch_side"], polarity=tr["options"]["polarity"],
                         join_gap_mm=join_gap_mm)
        k = c["kappa_per_m"]
        try:
            m = measure_tip(img, mm_per_px=c["mm_per_px"], settings=st)
        except CoastError:
            rows.append(Row(i, "raised", k, None, False, False, None))
            continue
        err = abs(m.kappa_per_m - k)
        cls = "ok" if err < 3 * m.kappa_std_per_m + 0.3 else "wrong"
        guess = any("guessed" in w or "blob over the tip" in w for w in m.warnings)
        unseen = any("frame the tip" in w or "no junction was found" in w for w in m.warnings)
        rows.append(Row(i, cls, k, m.kappa_per_m, guess, unseen, m.kappa_std_per_m))
        print(f"\r  seed {seed}: {i + 1}/{n}", end="", file=sys.stderr, flush=True)
    print(file=sys.stderr)
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[3, 4])
    ap.add_argument("--n", type=int, default=300, help="frames per seed")
    ap.add_argument("--join-gap-mm", type=float, default=TipSettings().join_gap_mm)
    ap.add_argument("--list", action="store_true", help="print every wrong reading")
    a = ap.parse_args(argv)
    print(f"cv2.getNumThreads() = {cv2.getNumThreads()}; join_gap_mm = {a.join_gap_mm:g}")
    head = ("seed", "frames", "ok", "raised", "wrong", "flipped", "base said", "(wrong)",
            "no junction said", "(wrong)", "wrong unsaid")
    print(" ".join(f"{h:>{max(6, len(h))}}" for h in head))
    t0 = time.perf_counter()
    tot = [0] * 9
    for seed in a.seeds:
        rows = sweep(seed, a.n, a.join_gap_mm)
        ok = sum(r.cls == "ok" for r in rows)
        raised = sum(r.cls == "raised" for r in rows)
        wrong = [r for r in rows if r.cls == "wrong"]
        # (a confident reading of the wrong sign: the base taken for the tip, not a reading of
        # about 0 that the noise put on the other side)
        flipped = sum(r.kappa_true * r.kappa < 0 and abs(r.kappa) > 3 * r.kappa_std
                      for r in wrong)
        line = [ok, raised, len(wrong), flipped, sum(r.base_said for r in rows),
                sum(r.base_said for r in wrong), sum(r.junction_said for r in rows),
                sum(r.junction_said for r in wrong),
                sum(not (r.base_said or r.junction_said) for r in wrong)]
        tot = [x + y for x, y in zip(tot, line, strict=True)]
        print(" ".join(f"{v:>{max(6, len(h))}}" for v, h in zip([seed, len(rows), *line], head,
                                                                  strict=True)))
        if a.list:
            for r in wrong:
                said = ", ".join(w for w, f in (("base said", r.base_said),
                                                ("no junction said", r.junction_said)) if f)
                print(f"      frame {r.frame}: {r.kappa:.3f} 1/m for {r.kappa_true:.3f}"
                      + (f"  ({said})" if said else ""))
    print(" ".join(f"{v:>{max(6, len(h))}}" for v, h in zip(["all", a.n * len(a.seeds), *tot],
                                                              head, strict=True)))
    print(f"{time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
