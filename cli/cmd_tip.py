"""``coast tip SOURCE``: curvature of the bending tip in camera frames."""

from __future__ import annotations

import csv
import dataclasses
import io
import math
import os
import warnings
from collections.abc import Iterator

import click

from coast_vision.cli._common import (
    FiniteFloatRange,
    command_line_errors,
    echo_json,
    nonempty_name,
    parse_xy,
    progress,
)
from coast_vision.errors import CoastError, FrameReadError, NoWireFound, SpacingMissing

#: The overlay's formats (matplotlib draws it, by suffix; none: PNG). Not
#: ``_common.check_image_path``, which asks OpenCV: it passes .bmp, which matplotlib cannot
#: write, and refuses .pdf and .svg, which it can
OVERLAY_SUFFIXES = (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".webp", ".svg", ".pdf")

CSV_COLUMNS = [
    "frame",
    "t_s",
    "kappa_per_m",
    "kappa_std_per_m",
    "status",
    "message",
    "radius_mm",
    "bend_angle_deg",
    "junction_x_px",
    "junction_y_px",
    "tip_x_px",
    "tip_y_px",
    "tip_heading_deg",
    "tip_in_view",
    "n_points",
    "rms_px",
    "junction_source",
]


def _parse_roi(value: str | None):
    if value is None:
        return None
    try:
        x, y, w, h = (int(float(v)) for v in value.split(","))
    except ValueError:
        raise click.BadParameter(  # noqa: B904 - a usage error, not a chained failure
            f"expected X,Y,WIDTH,HEIGHT in pixels, got {value!r}", param_hint="--roi"
        )
    if w <= 0 or h <= 0:
        raise click.BadParameter(f"width and height must be > 0, got {value!r}", param_hint="--roi")
    return (x, y, w, h)


def _check_overlay_path(ctx, param, value: str | None) -> str | None:
    """``--overlay``: refused before any work when empty or when its suffix is not one the
    overlay is drawn in (:data:`OVERLAY_SUFFIXES`)."""
    if nonempty_name("overlay.png")(ctx, param, value) is None:
        return None
    suffix = os.path.splitext(value)[1]
    if suffix and suffix.lower() not in OVERLAY_SUFFIXES:
        raise click.BadParameter(f"the overlay cannot be written as {suffix!r}; give a .png "
                                 "(or .jpg, .tif, .webp, .svg, .pdf) name", ctx, param)
    return value


def _overlay_bytes(image, measurement, suffix: str, **kwargs) -> bytes:
    """The overlay drawn by :func:`coast_vision.plots.tip.plot_tip_overlay`, as the bytes of a
    ``suffix`` file (drawn into a temporary folder, so that the command's files are then written
    all or none)."""
    from coast_vision.io import render_to_bytes
    from coast_vision.plots.tip import plot_tip_overlay

    name = f"overlay{suffix or '.png'}"
    return render_to_bytes(lambda d: plot_tip_overlay(image, measurement, d / name,
                                                      **kwargs))[name]


def _csv_bytes(rows) -> bytes:
    buf = io.StringIO()
    wr = csv.DictWriter(buf, fieldnames=CSV_COLUMNS, lineterminator="\n")
    wr.writeheader()
    for row in rows:
        wr.writerow(_csv_row(row))
    return buf.getvalue().encode("utf-8")


def _frames(source: str, selection, mm_per_px, calib) -> Iterator:
    """The frames of ``source`` (undistorted with ``calib``), and in the place of each frame
    that cannot be read its FrameReadError (an error row of its own: a folder's file that
    cannot be read had been left out of the CSV, and a DICOM frame cut off by a truncated file
    ended the run before the CSV was written, losing the frames measured); the reader's
    warnings go to stderr."""
    from coast_vision.calibration import undistort
    from coast_vision.frames import read_frames

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        it = read_frames(source, frames=selection, mm_per_px=mm_per_px, on_error="yield")
    for w in caught:
        progress(f"warning: {w.message}")
    while True:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            fr = next(it, None)
        for w in caught:
            progress(f"warning: {w.message}")
        if fr is None:
            return
        if calib is not None and not isinstance(fr, FrameReadError):
            fr = dataclasses.replace(
                fr,
                image=undistort(fr.image, calib),
                mm_per_px=calib.mm_per_px,
                mm_per_px_source="calibration",
            )
        yield fr


def _csv_row(row) -> dict:
    d = {
        "frame": row.frame,
        "t_s": row.t_s,
        "kappa_per_m": row.kappa_per_m,
        "kappa_std_per_m": row.kappa_std_per_m,
        "status": row.status,
        "message": row.message,
    }
    m = row.measurement
    if m is not None:
        d.update(
            radius_mm=m.radius_mm,
            bend_angle_deg=m.bend_angle_deg,
            junction_x_px=m.junction_px[0],
            junction_y_px=m.junction_px[1],
            tip_x_px=m.tip_px[0],
            tip_y_px=m.tip_px[1],
            tip_heading_deg=m.tip_heading_deg,
            tip_in_view=m.tip_in_view,
            n_points=m.n_points,
            rms_px=m.rms_px,
            junction_source=m.junction_source,
        )
    out = {}
    for k in CSV_COLUMNS:
        v = d.get(k, "")
        if isinstance(v, float):
            v = "" if not math.isfinite(v) else f"{v:.6g}"
        out[k] = v
    return out


@click.command("tip")
@click.argument("source")
@click.option(
    "--frame",
    "frame",
    type=int,
    default=None,
    help="Frame index to measure (default: the first; with --csv: all frames).",
)
@click.option(
    "--mm-per-px",
    type=FiniteFloatRange(min=0.0, min_open=True),
    default=None,
    help="Pixel spacing in the wire's plane (mm per pixel).",
)
@click.option(
    "--calibration",
    type=click.Path(dir_okay=False),
    default=None,
    help="camera.toml from 'coast calibrate checkerboard': undistorts and sets mm/px.",
)
@click.option(
    "--bending-length",
    "bending_length",
    type=FiniteFloatRange(min=0.0, min_open=True),
    default=None,
    help="Known bending length X_b (mm); default: found from the data.",
)
@click.option(
    "--notch-side",
    type=click.Choice(["left", "right"]),
    default="left",
    show_default=True,
    help="Screen side (along the travel direction) toward which kappa is positive.",
)
@click.option(
    "--polarity",
    type=click.Choice(["dark", "bright"]),
    default="dark",
    show_default=True,
    help="Dark wire on a bright background, or the reverse.",
)
@click.option("--base", "base", default=None, metavar="X,Y",
              help="A point near the wire's base (clamp) end, in the frame's pixels (y down; "
                   "also with --roi): which end is the base is then not guessed (a guess is "
                   "warned of, and a wrong one flips kappa's sign).")
@click.option("--roi", default=None, metavar="X,Y,W,H",
              help="Search only this rectangle: its top-left corner X,Y and its WIDTH,HEIGHT "
                   "in pixels (not the corners X0,Y0,X1,Y1 that walls, run and batch take).")
@click.option(
    "--overlay",
    type=click.Path(dir_okay=False),
    default=None,
    callback=_check_overlay_path,
    help="Write an overlay PNG (with --csv: of the last frame measured).",
)
@click.option(
    "--csv",
    "csv_path",
    type=click.Path(dir_okay=False),
    default=None,
    callback=nonempty_name("tip.csv"),
    help="Measure every frame; one CSV row per frame, failed frames kept with status=error.",
)
@click.option("--json", "as_json", is_flag=True, help="Print the result as JSON on stdout.")
def command(
    source,
    frame,
    mm_per_px,
    calibration,
    bending_length,
    notch_side,
    polarity,
    base,
    roi,
    overlay,
    csv_path,
    as_json,
) -> None:
    """Measure the bending tip's curvature in SOURCE (image, folder, video, camera:N).

    The wire is segmented, its sub-pixel centreline split into the straight and the bending part
    (a change point in curvature, or --bending-length back from the tip), and a geometric circle
    is fitted to the bending part. kappa is in 1/m, positive toward the notch side. JSON keys:
    kappa_per_m, radius_mm, kappa_std_per_m, bend_angle_deg, junction_px, tip_px,
    tip_heading_deg, rms_px, n_points, tip_in_view (pixels (x, y), y down), base_end (how the
    base end was told from the tip: given, clamp, blocked, view, or shape, a guess) and warnings
    (also on stderr; with --csv in an ok row's message): e.g. a --bending-length longer than
    the wire in view, when the whole visible wire is fitted, or a guessed base end (give
    --base).
    """
    from coast_vision.io import check_output_paths, write_outputs
    from coast_vision.tip import TipSettings, measure_tip_sequence, roi_box

    if mm_per_px is not None and calibration is not None:
        raise click.UsageError("give either --mm-per-px or --calibration, not both")
    roi_t = _parse_roi(roi)
    if (overlay is not None and csv_path is not None
            and os.path.abspath(overlay) == os.path.abspath(csv_path)):
        raise click.BadParameter(f"{overlay} is also the CSV; give another name",
                                 param_hint="--overlay")
    # before any work: where the files go (all are written, or none)
    outputs = [p for p in (csv_path, overlay) if p is not None]
    check_output_paths(outputs)
    calib = None
    if calibration is not None:
        from coast_vision.calibration import load_calibration

        calib = load_calibration(calibration)
    base_xy = parse_xy(base, "--base")
    settings = TipSettings(notch_side=notch_side, polarity=polarity,
                           base_px=base_xy if base_xy is not None else ())
    if csv_path is None:
        selection = [frame if frame is not None else 0]
    else:
        selection = None if frame is None else [frame]

    last = {}

    def on_frame(row) -> None:
        if csv_path is not None:
            if row.status == "ok":
                progress(
                    f"frame {row.frame}: kappa = {row.kappa_per_m:.3f} +/- "
                    f"{row.kappa_std_per_m:.3f} 1/m"
                )
                for note in row.measurement.warnings:
                    progress(f"frame {row.frame}: warning: {note}")
            else:
                progress(f"frame {row.frame}: error: {row.message}")

    def frames_kept() -> Iterator:
        for fr in _frames(source, selection, mm_per_px, calib):
            if isinstance(fr, FrameReadError):
                if csv_path is None:
                    raise fr  # the one frame asked for: the reader's error, as it says it
                yield fr  # its error row
                continue
            if "frame" not in last:
                # at the first frame, before any is measured, as a bad option is (exit 2):
                # every frame would fail for it (a sequence's frames share one size)
                if mm_per_px is None and calib is None and fr.mm_per_px is None:
                    raise SpacingMissing(f"{source}: the frames carry no pixel spacing; pass "
                                         "--mm-per-px or --calibration CAMERA.toml")
                if roi_t is not None:
                    roi_box(roi_t, fr.image.shape)
            last["frame"] = fr
            yield fr

    with command_line_errors():
        rows = measure_tip_sequence(
            frames_kept(),
            bending_length_mm=bending_length,
            roi=roi_t,
            settings=settings,
            on_frame=on_frame,
        )
    if not rows:
        raise NoWireFound(f"{source}: no frames to measure")

    files = []  # every file rendered first, then all written (or, on an error, none left)
    if csv_path is not None:
        files.append((csv_path, _csv_bytes(rows)))
    if overlay is not None and last.get("frame") is not None and rows[-1].measurement is not None:
        fr = last["frame"]
        files.append((overlay, _overlay_bytes(fr.image, rows[-1].measurement,
                                              os.path.splitext(overlay)[1],
                                              mm_per_px=fr.mm_per_px,
                                              title=f"{source} frame {fr.index}")))
    elif overlay is not None and csv_path is not None:
        progress(f"warning: no overlay written: the last frame ({rows[-1].frame}) was not "
                 "measured")
    if files:
        write_outputs(files)
    if overlay is not None and any(f == overlay for f, _ in files):
        progress(f"overlay written to {overlay}")

    if csv_path is not None:
        n_ok = sum(r.status == "ok" for r in rows)
        progress(f"{n_ok} of {len(rows)} frames measured; CSV written to {csv_path}")
        if as_json:
            echo_json([r.to_dict() for r in rows])
        if n_ok == 0:
            raise CoastError(
                f"no frame of {source} could be measured (first error: {rows[0].message})"
            )
        return

    row = rows[0]
    if row.status != "ok":
        raise NoWireFound(f"{source} frame {row.frame}: {row.message}")
    m = row.measurement
    for note in m.warnings:  # also in the JSON, as "warnings"
        progress(f"warning: {note}")
    if as_json:
        echo_json(m.to_dict())
        return
    click.echo(
        f"kappa          {m.kappa_per_m:.4f} +/- {m.kappa_std_per_m:.4f} 1/m  "
        f"(positive toward the notch side, {notch_side})"
    )
    click.echo(f"radius         {m.radius_mm:.2f} mm")
    click.echo(
        f"bend angle     {m.bend_angle_deg:.2f} deg over {m.bending_length_mm:.2f} mm "
        f"(junction by {m.junction_source})"
    )
    click.echo(f"junction       ({m.junction_px[0]:.1f}, {m.junction_px[1]:.1f}) px")
    click.echo(
        f"tip            ({m.tip_px[0]:.1f}, {m.tip_px[1]:.1f}) px"
        + ("" if m.tip_in_view else "  (out of view: last visible point)")
    )
    click.echo(f"tip heading    {m.tip_heading_deg:.2f} deg (counter-clockwise on screen from +x)")
    click.echo(f"fit            {m.n_points} points, rms {m.rms_px:.3f} px")
