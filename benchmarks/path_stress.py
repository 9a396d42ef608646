"""How the wall stage fails beyond the accuracy benchmark's frames (issue 3; no target).

    python benchmarks/path_stress.py [--n 100] [--seed 7] [--list] [--sets SET ...]
                                     [--jsonl FILE] [--compare OLD_FILE]

``path_accuracy.py`` renders the issue's ranges with a 10 mm vessel and the true start point.
This script varies what it holds fixed and goes past its ranges, and counts for each set how
the frames end: a path within 3x the accuracy p95 bounds (delta 9 %, theta 4.5 deg, a 7.5 mm
from the start given, or from the start the stage found when the truth knows that point: where
the centreline enters the field of view, where the vessel begins), an error raised (the stage
said it could not), a reversed path (without a start point the stage took the exit straight
for the entry: delta and theta right, the turn the other way, which the image alone cannot
tell), a bend cut by the view (the path says ``bend_cut``: delta and a within the bounds,
theta no more than 4.5 deg over the truth, a lower bound), or a silent failure (a path outside
those bounds with no error: what a user must not get).

- "issue ranges": delta 50-400 mm, theta 20-90 deg, a 20-60 mm, mm/px 0.15-0.4, 600-4000
  photons, as in path_accuracy; plus vessel diameters 4-16 mm with walls of 0.5-2 mm (at most
  30 % of the diameter), frames of 512-1024 px, no text on some, and the start point given for
  half of the frames only.
- "beyond": delta 30-600 mm, theta 10-150 deg, a 10-80 mm, exit straights 5-50 mm, mm/px
  0.1-0.5, 300-3000 photons.
- "thin walls": the issue's ranges at mm/px 0.15-0.25 on 1024 px frames, with walls of
  0.8-1.2 mm (at most 30 % of the diameter), whose soft projected edges the outer-wall test
  must still take (``soft_probe_factor``).
- "large frames": the issue's ranges on 1536 and 2048 px frames at mm/px 0.075-0.25, whose
  walls hold more pixels than ``max_points_per_wall`` (each set draws from its own generator,
  so adding this one left the others' frames as they were).
- "small field": the issue's ranges in a field of view of 45-80 % of the frame's width that
  need not hold any of the path: bends cut by the field's edge before their exit straight,
  whose theta the frame does not show (the stage must raise), and entry straights cut short.
- "begins in view": the issue's ranges with a lead-in of 5-20 mm before S, so that the vessel
  mostly begins inside the view. Without a start point a is checked against the rounded end's
  tip (a + lead-in + half the diameter), or against where the centreline enters the field of
  view when the vessel reaches the rim, whichever start the stage says it took.
- "scaled up": the issue's ranges on 512 and 640 px frames scaled up 2, 3 or 4 times
  (bicubic, at a pixel spacing as many times finer): vessels 20-200 px wide whose walls fall
  over 5-15 px, as a fine detector with a blurred focal spot shows them, which the stage's
  pixel thresholds are not tuned to (its coarser reading, ``WallSettings.coarser_levels``).

For every path with the right turn it also prints how the stage's standard errors compare
with its actual errors (median and 95th percentile of |error| / std, and the share over 3; a
from a start the stage found apart from a from a given one).

``--list`` prints every frame that ended silently wrong, with its render settings and how many
of the stage's own standard errors its largest error is (under 3: the stage reported the
path as that uncertain).

``--jsonl FILE`` writes every frame's outcome, one JSON object a line (set, seed, frame, class,
the reading and its errors, or the error's type). ``--compare OLD_FILE`` takes such a file from
a run of other code with the same ``--n`` and ``--seed`` and prints which frames changed class
(e.g. "raised -> ok: 10, ok -> silent: 1" per set, then each frame): a change to the stage
that reads more frames but makes one silent shows as such, where the totals alone can hide
it. For an A/B of a change: run with ``--jsonl`` before it, then with ``--compare`` after.
"""

from __future__ import annotations

import argparse
import collections
import json
import math
import sys
from pathlib import Path

import numpy as np

from coast_vision.errors import CoastError
from coast_vision.io import write_text_atomic
from coast_vision.sim.carm import render
from coast_vision.walls import extract_path

SETS = {
    "issue ranges": dict(a=(20, 60), delta=(50, 400), theta=(20, 90), mm=(0.15, 0.4),
                         photons=(600.0, 1500.0, 4000.0), exit=(20, 40)),
    "beyond": dict(a=(10, 80), delta=(30, 600), theta=(10, 150), mm=(0.1, 0.5),
                   photons=(300.0, 800.0, 3000.0), exit=(5, 50)),
    # the ranges at the fine end of its pixel sizes, with walls of 0.8-1.2 mm: the
    # projected edge of such a vessel falls over many pixels (soft_probe_factor's case)
    "thin walls": dict(a=(20, 60), delta=(50, 400), theta=(20, 90), mm=(0.15, 0.25),
                       photons=(600.0, 1500.0, 4000.0), exit=(20, 40), wall=(0.8, 1.2),
                       sizes=(1024,)),
    # the ranges on 1536 and 2048 px frames at finer pixels (the same fields of view
    # as 0.15-0.4 mm at 1024 px, about): walls of more pixels than max_points_per_wall
    "large frames": dict(a=(20, 60), delta=(50, 400), theta=(20, 90), mm=(0.075, 0.25),
                         photons=(600.0, 1500.0, 4000.0), exit=(20, 40),
                         sizes=(1536, 2048)),
    # the ranges in a field of view of 45-80 % of the frame, with no part of the path
    # required in it: bends that run off the field before their exit straight (or whose
    # entry straight is cut), which must raise or read the whole bend
    "small field": dict(a=(20, 60), delta=(50, 400), theta=(20, 90), mm=(0.15, 0.4),
                        photons=(600.0, 1500.0, 4000.0), exit=(20, 40), fov=(0.45, 0.8),
                        in_view_mm=0.0),
    # the ranges with the vessel beginning 5-20 mm before S, mostly inside the view:
    # without a start point a is checked against the rounded end's tip, or against where the
    # centreline enters the field of view when the vessel reaches the rim (see a_truth)
    "begins in view": dict(a=(20, 60), delta=(50, 400), theta=(20, 90), mm=(0.15, 0.4),
                           photons=(600.0, 1500.0, 4000.0), exit=(20, 40), lead=(5, 20)),
    # the ranges scaled up after rendering: walls many pixels wide and soft
    "scaled up": dict(a=(20, 60), delta=(50, 400), theta=(20, 90), mm=(0.15, 0.4),
                      photons=(600.0, 1500.0, 4000.0), exit=(20, 40), sizes=(512, 640),
                      upscale=(2, 3, 4)),
}


def _scaled_up(img: np.ndarray, truth: dict, k: int) -> tuple[np.ndarray, dict]:
    """The frame scaled up ``k`` times (bicubic) and its truth in the new pixels (OpenCV's
    resize puts source pixel u at k u + (k - 1) / 2; lengths in mm do not change)."""
    import cv2

    def px(p):
        return None if p is None else [k * v + (k - 1) / 2 for v in p]

    t = dict(truth, mm_per_px=truth["mm_per_px"] / k, start_px=px(truth["start_px"]),
             center_px=px(truth["center_px"]), fov_entry_px=px(truth.get("fov_entry_px")),
             tangent_px=[px(p) for p in truth["tangent_px"]],
             fov_center_px=px(truth["fov_center_px"]),
             fov_radius_px=None if truth["fov_radius_px"] is None else truth["fov_radius_px"] * k)
    return cv2.resize(img, None, fx=k, fy=k, interpolation=cv2.INTER_CUBIC), t


def _draw(i: int, rng: np.random.Generator, r: dict):
    for _ in range(200):
        kw = dict(a_mm=float(rng.uniform(*r["a"])),
                  delta_mm=float(math.exp(rng.uniform(math.log(r["delta"][0]),
                                                      math.log(r["delta"][1])))),
                  theta_deg=float(rng.uniform(*r["theta"])), turn=["left", "right"][i % 2],
                  mm_per_px=float(rng.uniform(*r["mm"])), seed=5000 + i,
                  size_px=int(rng.choice(list(r.get("sizes", (512, 640, 1024))))),
                  heading_deg=float(rng.uniform(-180, 180)),
                  exit_mm=float(rng.uniform(*r["exit"])),
                  photons=float(rng.choice(r["photons"])), branch=bool(rng.random() < 0.4),
                  guidewire=bool(rng.random() < 0.5), table_edge=bool(rng.random() < 0.3),
                  inverted=bool(rng.random() < 0.2), text=bool(rng.random() < 0.7),
                  vessel_diameter_mm=float(rng.uniform(4, 16)),
                  require_in_view_mm=r.get("in_view_mm", 10.0))
        # tube walls of 0.5-2 mm (the renderer's default is 2 mm on 10 mm), at most 30 % of the
        # diameter: a fixed 2 mm would leave a 4 mm vessel a 0.4 mm lumen, narrower than the
        # guidewire
        kw["wall_mm"] = float(min(rng.uniform(*r.get("wall", (0.5, 2.0))),
                                  0.3 * kw["vessel_diameter_mm"]))
        if "fov" in r:  # (drawn last: the other sets' frames stay as they were)
            kw["fov_radius_frac"] = float(rng.uniform(*r["fov"]))
        if "lead" in r:
            kw["lead_in_mm"] = float(rng.uniform(*r["lead"]))
        k = int(rng.choice(r["upscale"])) if "upscale" in r else 1
        try:
            img, truth = render(**kw)
        except ValueError:
            continue
        if k > 1:
            img, truth = _scaled_up(img, truth, k)
            kw["upscale"] = k
        return img, truth, kw
    return None


def a_truth(e, t: dict, kw: dict, with_start: bool) -> float | None:
    """The true a from the start the stage should have used: the given one. Without one (and
    the turn read right): for a vessel that begins inside the view (``lead_in_mm`` set),
    where its centreline enters the field of view when the vessel reaches the rim, else its
    rounded end's tip (a + lead-in + half the diameter), whichever start the stage says it
    took; for a vessel that comes from outside the frame, where the centreline enters the
    field of view when the stage started there and the renderer knows that point. Else None
    (a is not checked)."""
    if with_start:
        return t["a_mm"]
    if e.turn != t["turn"]:
        return None
    if "lead_in_mm" in kw:
        if t["a_from_fov_entry_mm"] is not None:
            return t["a_from_fov_entry_mm"]
        s_in = np.hypot(*(np.subtract(t["start_px"], t["fov_center_px"])))
        if t["fov_radius_px"] is None or s_in < t["fov_radius_px"]:  # S, so the tip, in view
            return kw["a_mm"] + kw["lead_in_mm"] + t["vessel_diameter_mm"] / 2
        return None
    if e.start_source == "fov_entry":
        return t["a_from_fov_entry_mm"]
    return None


def frame_record(name: str, seed: int, i: int, cls: str, *, est=None, errors=None,
                 error: str | None = None) -> dict:
    """One frame's outcome for ``--jsonl``: the set, seed and frame number (which identify the
    frame: each set draws from its own seeded generator), its class (ok, raised, reversed, cut,
    silent), and the reading (delta, theta, a, their stated standard errors and their errors
    against the truth, which reading read it, whether it said the bend is cut) or the error's
    type."""
    rec = {"set": name, "seed": seed, "frame": i, "class": cls}
    if est is not None:
        dd, dth, da = errors
        rec.update(delta_mm=round(est.delta_mm, 4), theta_deg=round(est.theta_deg, 4),
                   a_mm=round(est.a_mm, 4), turn=est.turn,
                   delta_std_mm=round(est.delta_std_mm, 4),
                   theta_std_deg=round(est.theta_std_deg, 4), a_std_mm=round(est.a_std_mm, 4),
                   delta_err_pct=round(dd, 4), theta_err_deg=round(dth, 4),
                   a_err_mm=round(da, 4), downsample=est.downsample,
                   blur_sigma_px=est.blur_sigma_px, vessel_fraction=est.vessel_fraction,
                   bend_cut=est.bend_cut)
    if error is not None:
        rec["error"] = error
    return rec


def compare(old: list[dict], new: list[dict]) -> None:
    """Print how the frames' classes moved from ``old`` records to ``new`` (per set: a count for
    every class change, then the frames that changed class; frames in only one of them are
    left out), and how many kept their class but read other numbers (in the fields both
    records have: records of an older tool may lack some)."""
    def key(r: dict) -> tuple:
        return r["set"], r["seed"], r["frame"]

    def what(x: dict) -> str:
        if "error" in x:
            return f"{x['class']} ({x['error']})"
        return (f"{x['class']} (delta {x['delta_err_pct']:.1f} %, theta "
                f"{x['theta_err_deg']:.1f} deg, a {x['a_err_mm']:.1f} mm, 1/{x['downsample']})")

    before = {key(r): r for r in old}
    moves: dict[str, collections.Counter] = {}
    changed, other = [], 0
    for r in new:
        o = before.get(key(r))
        if o is None:
            continue
        if o["class"] != r["class"]:
            moves.setdefault(r["set"], collections.Counter())[(o["class"], r["class"])] += 1
            changed.append((o, r))
        elif any(o[k] != r[k] for k in o.keys() & r.keys()):
            other += 1
    print(f"\ncompared with the old records: {len(changed)} frames changed class, {other} more "
          "kept it with other numbers")
    for name, c in moves.items():
        print(f"  {name:13s} " + ", ".join(f"{a} -> {b}: {k}" for (a, b), k in sorted(c.items())))
    for o, r in changed:
        print(f"    {r['set']} seed {r['seed']} #{r['frame']}: {what(o)} -> {what(r)}")


def run_set(name: str, n: int, seed: int, show: bool, record: list | None = None) -> None:
    """Run one set and print its counts; with ``record`` (a list), append each frame's
    outcome to it (see :func:`frame_record`)."""
    rng = np.random.default_rng(seed)
    out = collections.Counter()
    coarser = 0  # frames read only at a coarser resolution (walls many pixels wide)
    unflagged = 0  # reversed paths whose estimate did not say the entry was a guess
    silent = []
    zs: dict[str, list[float]] = {"delta": [], "theta": [], "a": [], "a (start found)": []}
    for i in range(n):
        drawn = _draw(i, rng, SETS[name])
        if drawn is None:
            continue
        img, t, kw = drawn
        with_start = bool(rng.random() < 0.5)
        try:
            e = extract_path(img, mm_per_px=t["mm_per_px"],
                             start_px=t["start_px"] if with_start else None)
        except CoastError as exc:
            out["raised"] += 1
            if record is not None:
                record.append(frame_record(name, seed, i, "raised", error=type(exc).__name__))
            continue
        coarser += e.downsample > 1
        dd = 100 * abs(e.delta_mm - t["delta_mm"]) / t["delta_mm"]
        dth = abs(e.theta_deg - t["theta_deg"])
        a_true = a_truth(e, t, kw, with_start)
        da = abs(e.a_mm - a_true) if a_true is not None else 0.0
        close = dd <= 9 and dth <= 4.5 and da <= 7.5
        # the errors in the stage's own standard errors
        z_d = abs(e.delta_mm - t["delta_mm"]) / max(e.delta_std_mm, 1e-9)
        z_t = dth / max(e.theta_std_deg, 1e-9)
        z_a = da / max(e.a_std_mm, 1e-9) if a_true is not None else 0.0
        if e.turn == t["turn"]:  # the stage's standard errors against its actual errors
            zs["delta"].append(z_d)
            zs["theta"].append(z_t)
            if a_true is not None:
                zs["a" if with_start else "a (start found)"].append(z_a)
        # a bend that runs off the view, said so (bend_cut): delta and a must be right, theta
        # only a lower bound
        low = e.bend_cut and dd <= 9 and da <= 7.5 and e.theta_deg <= t["theta_deg"] + 4.5
        if close and e.turn == t["turn"]:
            cls = "ok"
        elif close and not with_start:
            cls = "reversed"
        elif low and (e.turn == t["turn"] or not with_start):
            cls = "cut"
        else:
            cls = "silent"
        out[cls] += 1
        if record is not None:
            record.append(frame_record(name, seed, i, cls, est=e, errors=(dd, dth, da)))
        if cls == "reversed":
            if not e.entry_guessed:
                unflagged += 1
                silent.append((i, dd, dth, math.nan, math.nan, False, with_start,
                               {**kw, "reversed": "not flagged entry_guessed"}))
        elif cls == "silent":
            # how far off in the stage's own standard errors: a frame it flags as uncertain
            # (|z| < 3) differs from one it reports as precise
            z = max(z_d, z_t, z_a)
            silent.append((i, dd, dth, da, z, e.turn == t["turn"], with_start, kw))
    total = sum(out.values())
    print(f"{name:13s} {total:4d} frames: {out['ok']:4d} ok  {out['raised']:4d} raised  "
          f"{out['reversed']:4d} reversed (no start)  {out['cut']:4d} cut (theta said to be a "
          f"lower bound)  {out['silent']:4d} silent"
          + (f"  ({coarser} read at a coarser resolution)" if coarser else "")
          + (f"  ({unflagged} reversed NOT flagged entry_guessed)" if unflagged else ""))
    cal = [f"{k} {np.median(v):.2f} / {np.percentile(v, 95):.2f} "
           f"({100 * np.mean(np.array(v) > 3):.1f} % over 3)" for k, v in zs.items() if v]
    print("    |error| / stated std (about 0.67 median and 2 p95 if right): " + ", ".join(cal))
    if show:
        for i, dd, dth, da, z, turn_ok, ws, kw in silent:
            short = {k: (round(v, 2) if isinstance(v, float) else v) for k, v in kw.items()}
            print(f"    #{i}: |d delta| {dd:.1f} %, |d theta| {dth:.1f} deg, |d a| {da:.1f} mm, "
                  f"largest error {z:.1f} of the stage's standard errors, "
                  f"turn {'ok' if turn_ok else 'wrong'}, start {'given' if ws else 'guessed'}; "
                  f"{short}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=100, help="frames per set")
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--list", action="store_true", help="print the silent failures")
    ap.add_argument("--sets", nargs="+", choices=list(SETS), default=list(SETS),
                    metavar="SET", help=f"which sets (default all: {', '.join(SETS)})")
    ap.add_argument("--jsonl", type=Path, metavar="FILE",
                    help="write every frame's outcome to FILE, one JSON object a line (set, "
                         "seed, frame, class, the reading and its errors, or the error)")
    ap.add_argument("--compare", type=Path, metavar="FILE",
                    help="a --jsonl file of an earlier run (other code, the same --n and "
                         "--seed): print which frames changed class")
    args = ap.parse_args(argv)
    old = None
    if args.compare is not None:  # read first: a missing file fails before the long run
        old = [json.loads(line) for line in args.compare.read_text().splitlines() if line]
    record: list[dict] = []
    for name in args.sets:
        run_set(name, args.n, args.seed, args.list, record)
    if args.jsonl is not None:
        write_text_atomic(args.jsonl, "".join(json.dumps(r) + "\n" for r in record))
    if old is not None:
        compare(old, record)
    return 0


if __name__ == "__main__":
    sys.exit(main())
