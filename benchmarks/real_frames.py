"""The wall stage on the real XA frames IM6.dcm and IM8.dcm (issue 3, section 4, "Real frames").

    python benchmarks/real_frames.py [--real DIR] [--write-docs] [--boxes]

The phantom is static, so every frame of a file shows the same tube under fresh quantum noise:
delta must agree across the frames. Target: every frame gives a result and the coefficient of
variation (std / mean, ddof = 1) of delta is <= 1 %. For each file the script runs
:func:`coast_vision.walls.extract_path` on every frame with the ROI and the ``[walls]`` settings
below (one table for both files: these are 1.5-3 mm plastic tubes, not an aorta), prints one row
per frame and the summary, and also reports the neighbourhood of the ROI (the same ROI shifted
and grown by 5 px in every combination) so that a reader sees whether the figure depends on the
exact box. ``--write-docs`` rewrites ``docs/real_im6_overlay.png`` and ``docs/real_im8_overlay.png``
(frame 0 with the ROI beside the stage's overlay of the ROI).

Data: "X-Ray-Angio-data" Dataset I (static phantom), Vukicevic et al., Sci Rep 8, 1711 (2018),
doi:10.1038/s41598-018-19440-9; see ``shared/real_images/SOURCES.md``.
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import os
import statistics
import sys
import warnings
from pathlib import Path

import numpy as np

from coast_vision.errors import CoastError
from coast_vision.frames import read_frames
from coast_vision.pipeline import load_settings_table
from coast_vision.settings import settings_from_mapping
from coast_vision.walls import WallSettings, extract_path

#: The ``[walls]`` table used for both files: the installed recipe ``tube_phantom``
#: (``pipelines/tube_phantom.toml``, which says why each value differs from the default; see
#: docs/real_frames.md), so that the CLI's ``--settings tube_phantom`` is what is measured here.
TUBE_SETTINGS = load_settings_table("tube_phantom", "walls")

#: One clearly curved tube per file: ROI (x0, y0, x1, y1) in pixels, y down.
ROIS = {
    "IM8": (160, 160, 270, 280),  # the tube that rises from the bottom and turns right
    "IM6": (30, 130, 160, 250),  # the thin hook at the top left
}


def _default_real_dir() -> Path:
    env = os.environ.get("COAST_REAL_IMAGES")
    if env:
        return Path(env)
    return Path(__file__).resolve().parents[2] / "shared" / "real_images"


def run_file(frames, roi, settings):
    rows = []
    for f in frames:
        try:
            e = extract_path(f.image, mm_per_px=f.mm_per_px, roi=roi, settings=settings)
            rows.append((f.index, e, None))
        except CoastError as exc:
            rows.append((f.index, None, str(exc)))
    return rows


def summary(rows):
    d = np.array([e.delta_mm for _, e, _ in rows if e is not None])
    n_ok = d.size
    cv = float(d.std(ddof=1) / d.mean() * 100) if n_ok >= 2 else float("nan")
    return n_ok, len(rows), (float(d.mean()) if n_ok else float("nan")), cv


def write_overlay(path: Path, frame, roi, estimate) -> None:
    import cv2

    from coast_vision.frames import to_uint8
    from coast_vision.io import write_image_atomic
    from coast_vision.plots.walls import render_overlay

    g = to_uint8(frame.image)
    left = cv2.cvtColor(g, cv2.COLOR_GRAY2BGR)
    cv2.rectangle(left, roi[:2], roi[2:], (0, 200, 255), 2)
    cv2.putText(
        left,
        f"{Path(frame.source).stem} ROI",
        (roi[0], max(roi[1] - 8, 14)),
        cv2.FONT_HERSHEY_SIMPLEX,
        0.5,
        (0, 200, 255),
        1,
        cv2.LINE_AA,
    )
    # the stage's own overlay of the ROI (render_overlay's zoom: its text, flags and legend);
    # the ROI's rectangle is the crop's border, so it is left to the left panel
    right = render_overlay(frame.image, dataclasses.replace(estimate, roi_px=None),
                           zoom_px=roi, min_size_px=512,
                           title=f"{Path(frame.source).stem} frame {frame.index}, ROI {roi}")
    h = max(left.shape[0], right.shape[0])
    pad = lambda im: cv2.copyMakeBorder(im, 0, h - im.shape[0], 0, 0, cv2.BORDER_CONSTANT)  # noqa: E731
    write_image_atomic(path, np.hstack([pad(left), pad(right)]))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--real", type=Path, default=_default_real_dir())
    ap.add_argument("--write-docs", action="store_true")
    ap.add_argument("--no-neighbourhood", action="store_true")
    ap.add_argument("--boxes", action="store_true",
                    help="print every ROI of the neighbourhood: frames with a result, the "
                         "frames that raised, delta's mean and CV, theta's mean")
    args = ap.parse_args()
    folder = args.real / "xa_phantom_vukicevic2018"
    if not folder.is_dir():
        print(f"real frames not found in {folder} (set COAST_REAL_IMAGES)", file=sys.stderr)
        return 2
    warnings.simplefilter("ignore")
    settings = settings_from_mapping(WallSettings, TUBE_SETTINGS)
    ok_all = True
    for name, roi in ROIS.items():
        frames = list(read_frames(folder / f"{name}.dcm"))
        rows = run_file(frames, roi, settings)
        print(
            f"\n{name}.dcm: {len(frames)} frames, {frames[0].mm_per_px:.4f} mm/px "
            f"({frames[0].mm_per_px_source}), ROI {roi}"
        )
        print(f"{'frame':>5} {'delta_mm':>9} {'+-std':>6} {'theta_deg':>9} {'a_mm':>6} turn "
              "(theta >: the bend runs off the ROI, a lower bound)")
        for i, e, err in rows:
            if e is None:
                print(f"{i:>5}  error: {err}")
            else:
                print(
                    f"{i:>5} {e.delta_mm:9.3f} {e.delta_std_mm:6.3f} "
                    f"{'>' if e.bend_cut else ' '}{e.theta_deg:8.2f} {e.a_mm:6.2f} {e.turn}"
                )
        n_ok, n, mean, cv = summary(rows)
        met = n_ok == n and cv <= 1.0
        ok_all &= met
        print(
            f"  {n_ok}/{n} frames with a result; delta mean {mean:.3f} mm, CV {cv:.2f} % "
            f"(target: every frame and CV <= 1 %: {'met' if met else 'NOT met'})"
        )
        if not args.no_neighbourhood:
            cvs, full = [], 0
            for dx, dy, gx, gy in itertools.product((-5, 0, 5), repeat=4):
                r = (roi[0] + dx - gx, roi[1] + dy - gy, roi[2] + dx + gx, roi[3] + dy + gy)
                rr = run_file(frames, r, settings)
                nk, nn, mean_r, c = summary(rr)
                full += nk == nn
                if nk == nn:
                    cvs.append(c)
                if args.boxes:
                    th = [e.theta_deg for _, e, _ in rr if e is not None]
                    bad = [i for i, e, _ in rr if e is None]
                    print(f"    ROI {r}: {nk}/{nn} frames, delta {mean_r:.2f} mm, CV {c:.2f} %, "
                          f"theta {statistics.fmean(th) if th else float('nan'):.1f} deg"
                          + (f", raised on frames {bad}" if bad else ""))
            print(
                f"  neighbourhood (81 ROIs shifted/grown by 5 px): every frame in {full}/81; "
                f"median CV of those {statistics.median(cvs) if cvs else float('nan'):.2f} %, "
                f"CV <= 1 % in {sum(c <= 1.0 for c in cvs)}/81"
            )
        # the one setting that moves these CVs most: how many px of each wall piece's ends are
        # left out of its fit (the default 4 px is 6 deg of a 40 px arc at each end)
        scan = []
        for m in (0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0):
            sm = dataclasses.replace(settings, split_margin_px=m)
            nk, nn, _, c = summary(run_file(frames, roi, sm))
            scan.append(f"{m:g}: {c:.2f} %" + ("" if nk == nn else f" ({nk}/{nn} frames)"))
        print("  CV by split_margin_px at this ROI: " + ", ".join(scan))
        if args.write_docs:
            first = next((r for r in rows if r[1] is not None), None)
            if first is not None:
                docs = Path(__file__).resolve().parents[1] / "docs"
                write_overlay(
                    docs / f"real_{name.lower()}_overlay.png", frames[first[0]], roi, first[1]
                )
    if args.write_docs:
        write_junction_figure(folder / "IM6.dcm",
                              Path(__file__).resolve().parents[1] / "docs"
                              / "real_im6_junction_batch.png")
    return 0 if ok_all else 1


#: An IM6 box shifted 5 px right and down, which takes in the junction of the hook with a
#: thicker tube (docs/real_frames.md): some frames read a second path there.
JUNCTION_ROI = (35, 135, 165, 255)


def write_junction_figure(path_dcm: Path, dest: Path) -> None:
    """``coast batch --plot`` of IM6 at :data:`JUNCTION_ROI`: the batch figure of a run that
    reads two different paths."""
    import shutil
    import tempfile

    from coast_vision.batch import run_batch

    with tempfile.TemporaryDirectory() as tmp:
        run_batch([path_dcm], Path(tmp) / "out", settings=TUBE_SETTINGS, roi=JUNCTION_ROI,
                  overlays=False, plot=True)
        shutil.copyfile(Path(tmp) / "out" / "summary.png", dest)


if __name__ == "__main__":
    sys.exit(main())
