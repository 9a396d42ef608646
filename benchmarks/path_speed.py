"""Speed of the wall stage and of ``coast batch`` (issue 3, section 4).

    python benchmarks/path_speed.py [--reps 60] [--frames 200] [--workers 2] [--batch-reps 5]
                                    [--sizes 640 1024]

1. ``extract_path`` on an in-memory 1024x1024 rendered frame against ``cv2.GaussianBlur`` +
   ``cv2.Canny`` (sigma 1.5, thresholds 20/50, as the stage uses) on the same frame, interleaved
   in the same run with the same OpenCV thread setting (the default, then one thread on both
   sides); target: ratio <= 5.
2. ``run_batch`` over ``--frames`` PNG files (written to a temporary folder) with
   ``--workers`` processes, against a loop that only decodes the same files with cv2.imread;
   target: batch throughput >= 60 % of the decode-only loop. Measured with PNG overlays (the
   default of ``coast batch``), with JPEG overlays (``--overlay-format jpg``) and without
   (``--no-overlays``), at each of ``--sizes``: 640 px
   (the bundled samples) and 1024 px (the size of the stage's target above; the issue does not
   say which). The field of view is the same 224 mm at both. The ratio depends on the size:
   decoding a PNG grows with its pixels, the stage's cost much less. Each mode is also run in
   one process; that time divided by the workers is the ceiling perfect scaling would reach
   (printed beside it), which tells a short pool from a stage that is too slow at that size.
   First, ``--workers`` decode loops run at once against one alone: the host's own scaling,
   the most any pool can gain (two cores that share caches and a hypervisor give less than 2).
   In every round, one worker's work on one frame is timed part by part (decode,
   ``extract_path``, overlay drawing, overlay encoding and writing; one process, one OpenCV
   thread), and the ceiling those parts give is printed: where the time goes, on this host.
   The loop and the modes run in ``--batch-reps`` rounds (the modes' order rotated from round to
   round); each figure is the median over the rounds of its ratio to the same round's decode
   loop.
Medians are reported.
"""

from __future__ import annotations

import argparse
import inspect
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import cv2

from coast_vision.batch import OVERLAY_LEVELS, _write_overlay, run_batch
from coast_vision.io import write_image_atomic
from coast_vision.plots.walls import render_overlay
from coast_vision.sim.carm import render
from coast_vision.walls import extract_path


def stage_speed(reps: int) -> float:
    img, t = render(a_mm=40, delta_mm=150, theta_deg=45, turn="left", mm_per_px=0.25,
                    size_px=1024, seed=3, heading_deg=-80.0, guidewire=True)
    e = extract_path(img, mm_per_px=0.25, start_px=t["start_px"])
    base, stage = [], []
    for _ in range(reps):
        t0 = time.perf_counter()
        cv2.Canny(cv2.GaussianBlur(img, (0, 0), 1.5), 20, 50)
        base.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        extract_path(img, mm_per_px=0.25, start_px=t["start_px"])
        stage.append(time.perf_counter() - t0)
    mb, ms = statistics.median(base) * 1e3, statistics.median(stage) * 1e3
    # the ratio of each interleaved pair, then their median: a slow spell of the shared
    # machine then slows both sides of a pair instead of moving one median
    ratio = statistics.median(s_ / b_ for s_, b_ in zip(stage, base, strict=True))
    print(f"1024x1024 frame (delta {e.delta_mm:.2f} mm of 150), {reps} interleaved reps, "
          f"OpenCV threads {cv2.getNumThreads()}")
    print(f"  {'GaussianBlur + Canny':28s} {mb:8.2f} ms (median)")
    print(f"  {'extract_path':28s} {ms:8.2f} ms (median)")
    print(f"  ratio {ratio:.1f}x (median of the {reps} pairs' ratios; of the medians "
          f"{ms / mb:.1f}x)  (target <= 5x: {'met' if ratio <= 5 else 'NOT met'})")
    return ratio


def cpu_model() -> str:
    """The processor's name as Linux reports it (the figures move with the host: the same code
    gave 60 % on one 2-core machine and 47-49 % on another)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    import platform

    return platform.processor() or "unknown"


def bytecode_state() -> str:
    """Whether this package's modules have fresh bytecode in ``__pycache__``.

    The batch's child processes import the package as they start. ``pip install .`` compiles it;
    ``pip install -e .`` leaves it to the first import, which writes nothing when
    PYTHONDONTWRITEBYTECODE is set (these machines set it). Without bytecode each child compiles
    the modules it imports (about 0.1 s at its start and in its first frame here), which cost
    the batch figure 2.4 points in six alternating runs on 2026-12-18."""
    import importlib.util

    import coast_vision

    src = sorted(Path(coast_vision.__file__).parent.rglob("*.py"))
    fresh = 0
    for f in src:
        pyc = Path(importlib.util.cache_from_source(str(f)))
        fresh += pyc.exists() and pyc.stat().st_mtime >= f.stat().st_mtime
    if fresh == len(src):
        return "present"
    env = " (PYTHONDONTWRITEBYTECODE is set)" if os.environ.get("PYTHONDONTWRITEBYTECODE") else ""
    return (f"{len(src) - fresh} of {len(src)} modules without it{env}: the workers compile "
            "them as they start; `python -m compileall coast_vision` or `pip install .` adds it")


PARTS = ("decode (cv2.imread)", "extract_path", "overlay drawing", "overlay PNG encode + write")
#: the overlay width a batch draws by default (run_batch's own default, not a copy of it)
OVERLAY_MAX_PX = inspect.signature(run_batch).parameters["overlay_max_px"].default


def frame_costs(files: list[Path], mm: float, out: Path, parts: dict[str, list[float]]) -> None:
    """One worker's work on each of ``files``, part by part (one OpenCV thread, as a batch
    worker runs): decode, ``extract_path``, drawing the overlay, encoding it as PNG and writing
    it to ``out``. The seconds are appended to ``parts`` (keys :data:`PARTS`)."""
    n_threads = cv2.getNumThreads()
    cv2.setNumThreads(1)
    try:
        for p in files:
            t0 = time.perf_counter()
            img = cv2.imread(str(p), cv2.IMREAD_UNCHANGED)
            t1 = time.perf_counter()
            est = extract_path(img, mm_per_px=mm)
            t2 = time.perf_counter()
            ov = render_overlay(img, est, title=p.name, max_size_px=OVERLAY_MAX_PX,
                                levels=OVERLAY_LEVELS)
            t3 = time.perf_counter()
            _write_overlay(out, ov)  # what a batch worker does with it
            t4 = time.perf_counter()
            for k, a, b in zip(PARTS, (t0, t1, t2, t3), (t1, t2, t3, t4), strict=True):
                parts[k].append(b - a)
    finally:
        cv2.setNumThreads(n_threads)


def print_costs(parts: dict[str, list[float]], workers: int, rounds: int, n: int) -> None:
    """The parts' medians and the ceiling they give: ``workers`` x decode / their sum, what
    ``workers`` perfect processes would reach against the decode-only loop."""
    med = {k: 1e3 * statistics.median(v) for k, v in parts.items()}
    total = sum(med.values())
    print(f"  one frame in one worker, part by part (1 OpenCV thread; medians of {rounds} rounds "
          f"x {n} frames):")
    for k, v in med.items():
        print(f"    {k:28s} {v:6.2f} ms  {100 * v / total:4.0f} %")
    ceil = workers * med[PARTS[0]] / total
    print(f"    {'sum':28s} {total:6.2f} ms; {workers} perfect workers: {100 * ceil:.1f} % of "
          f"the decode-only loop")


def decode_seconds(files: list[Path]) -> float:
    """Seconds to decode ``files`` with cv2.imread: the decode-only loop of the batch target."""
    t0 = time.perf_counter()
    for p in files:
        cv2.imread(str(p), cv2.IMREAD_UNCHANGED)
    return time.perf_counter() - t0


def _decode_in_child(files: list[Path]) -> float:
    """:func:`decode_seconds` at one OpenCV thread, as a batch worker runs (in a child)."""
    cv2.setNumThreads(1)
    return decode_seconds(files)


def host_scaling(files: list[Path], workers: int, reps: int = 3) -> float:
    """How much faster ``workers`` decode loops run at once than one alone, on this host: the
    most any pool of ``workers`` processes can gain over one (caches, memory and the
    hypervisor are shared; 1.76-1.93 for two on 2026-12-18's host). Prints and returns it."""
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn")) as ex:
        list(ex.map(_decode_in_child, [files[:1]] * workers))  # started
        one, many = [], []
        for _ in range(reps):
            one.append(next(ex.map(_decode_in_child, [files])))
            many.append(max(ex.map(_decode_in_child, [files] * workers)))
    scaling = workers * statistics.median(one) / statistics.median(many)
    print(f"  host: {workers} decode loops at once run {scaling:.2f}x as fast as one (medians of "
          f"{reps}; {workers} is the most a pool of {workers} can gain)")
    return scaling


def batch_speed(n: int, workers: int, size: int = 640, reps: int = 5) -> None:
    mm = 0.35 * 640 / size  # the same field of view (224 mm) at every frame size
    modes = ((True, "png"), (True, "jpg"), (False, "png"))
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp) / "frames"
        d.mkdir()
        distinct = []
        for k in range(10):
            img, _ = render(a_mm=30 + k, delta_mm=80 + 10 * k, theta_deg=30 + 3 * k,
                            turn=["left", "right"][k % 2], mm_per_px=mm, size_px=size,
                            seed=k, heading_deg=-90.0 + 17 * k, guidewire=bool(k % 2))
            distinct.append(img)
        for i in range(n):
            write_image_atomic(d / f"f{i:04d}.png", distinct[i % 10])
        files = sorted(d.iterdir())

        def batch(w: int, overlays: bool, fmt: str) -> tuple[float, int]:
            res = run_batch([d], Path(tmp) / "out", workers=w, mm_per_px=mm,
                            overlays=overlays, overlay_format=fmt)
            return res.elapsed_s, res.n_ok

        # each round: the decode-only loop, then every mode with the workers and in one
        # process; a mode's figure is the median over the rounds of its time against the decode
        # loop of the same round (a slow spell of the shared machine then slows both sides of a
        # ratio instead of moving one median)
        dec, tb, t1, ok = [], {m: [] for m in modes}, {m: [] for m in modes}, {}
        parts: dict[str, list[float]] = {k: [] for k in PARTS}
        costs_out = Path(tmp) / "parts.png"
        sample = files[:10]  # the distinct frames
        frame_costs(sample, mm, costs_out, {k: [] for k in PARTS})  # warm: lazy imports
        for r in range(reps):
            dec.append(decode_seconds(files))
            # one worker's frame part by part, once a round: in the same spells as the runs
            frame_costs(sample, mm, costs_out, parts)
            # the modes in a rotated order, so that no mode always runs first after the
            # one-core decode loop (one pair of runs back to back suggested that place costs:
            # PNG overlays at 1024 px 57.4 % first, 61.7 % second; a second pair did not
            # show it beyond the noise: PNG 55.4 and 58.7 %, JPEG 64.2 first and 60.2 second)
            for m in modes[r % len(modes):] + modes[:r % len(modes)]:
                t, ok[m] = batch(workers, *m)
                tb[m].append(t)
                if workers > 1:
                    t1[m].append(batch(1, *m)[0])
        t_dec = statistics.median(dec)
        print(f"\n{n} PNG frames {size}x{size}, {workers} workers, {reps} rounds (medians)")
        if workers > 1:
            host_scaling(files, workers)
        print_costs(parts, workers, reps, len(sample))
        print(f"  {'decode-only loop':28s} {t_dec:8.2f} s  {n / t_dec:8.1f} frames/s")
        for m in modes:
            overlays, fmt = m
            shares = [d_ / b_ for d_, b_ in zip(dec, tb[m], strict=True)]
            share = statistics.median(shares)
            t = statistics.median(tb[m])
            label = f"coast batch ({fmt + ' overlays' if overlays else 'no overlays'})"
            print(f"  {label:28s} {t:8.2f} s  {n / t:8.1f} frames/s  = {100 * share:5.1f} % "
                  f"of decode-only (target >= 60 %: {'met' if share >= 0.6 else 'NOT met'})"
                  f"  [{ok[m]}/{n} ok; rounds {100 * min(shares):.1f}-{100 * max(shares):.1f} %]")
            if workers > 1:
                # the ceiling: the same work in one process, divided by the workers (perfect
                # scaling, no start-up). Below 60 % the target cannot be met at this size
                # without a faster stage or cheaper overlays, whatever the pool does
                ceil = statistics.median(workers * d_ / s_ for d_, s_ in zip(dec, t1[m],
                                                                              strict=True))
                s1 = statistics.median(t1[m])
                print(f"  {'  1 worker':28s} {s1:8.2f} s  {n / s1:8.1f} frames/s; {workers} "
                      f"workers run {s1 / t:.2f}x as fast; perfect scaling would give "
                      f"{100 * ceil:5.1f} % (the ceiling at this size)")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--reps", type=int, default=60)
    ap.add_argument("--frames", type=int, default=200)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--batch-reps", type=int, default=5,
                    help="rounds of the batch comparison (each: the decode loop, then every mode)")
    ap.add_argument("--sizes", type=int, nargs="*", default=[640, 1024],
                    help="frame sizes of the batch runs (px; the samples are 640, the stage's "
                         "speed target is at 1024)")
    args = ap.parse_args(argv)
    n_threads = cv2.getNumThreads()
    print(f"OpenCV threads: {n_threads}  (batch workers run with 1 each); CPU: {cpu_model()}, "
          f"{os.cpu_count()} logical")
    print(f"bytecode of coast_vision: {bytecode_state()}")
    stage_speed(args.reps)
    # the same comparison with one OpenCV thread on both sides: the stage is mostly
    # single-threaded Python, so the ratio at the default setting moves with how free the
    # second core is; one thread gives the baseline of about 3 ms that the issue quotes
    if n_threads > 1:
        cv2.setNumThreads(1)
        try:
            stage_speed(args.reps)
        finally:
            cv2.setNumThreads(n_threads)
    for size in args.sizes:
        batch_speed(args.frames, args.workers, size, args.batch_reps)
    return 0


if __name__ == "__main__":
    sys.exit(main())
