"""``coast walls SOURCE``: the path {a, delta, theta} of the vessel in one C-arm frame."""

from __future__ import annotations

import warnings

import click

from coast_vision.cli._common import (
    FiniteFloatRange,
    check_image_path,
    command_line_errors,
    echo_json,
    parse_roi,
    parse_xy,
    walls_settings,
    walls_settings_option,
)


def _fmt(v: float, nd: int = 2) -> str:
    return f"{v:.{nd}f}"


@click.command("walls")
@click.argument("source")
@click.option("--frame", "frame", type=int, default=0, show_default=True,
              help="Frame index in SOURCE (negative counts from the end).")
@click.option("--mm-per-px", type=FiniteFloatRange(min=0.0, min_open=True), default=None,
              help="Pixel spacing (mm per pixel); default: from the file (DICOM PixelSpacing, "
                   "or ImagerPixelSpacing over EstimatedRadiographicMagnificationFactor).")
@click.option("--start", "start", default=None, metavar="X,Y",
              help="Start point in pixels (y down); default: where the vessel enters the field "
                   "of view on its straight side (with a straight at each end of the bend in "
                   "view: the one whose vessel runs out of the view, else the longer; give "
                   "--start when the wire comes in by the other).")
@click.option("--roi", "roi", default=None, metavar="X0,Y0,X1,Y1",
              help="Only analyse this rectangle (pixels).")
@click.option("--overlay", "overlay", type=click.Path(dir_okay=False), default=None,
              callback=check_image_path, metavar="PNG",
              help="Write the overlay (edges, walls, fits, centreline, a/delta/theta) to this "
                   "file; when no path is found, the reason and what the stage had found.")
@walls_settings_option
@click.option("--json", "as_json", is_flag=True, help="Print the result as JSON on stdout.")
def command(source: str, frame: int, mm_per_px: float | None, start: str | None, roi: str | None,
            overlay: str | None, settings_spec: str | None, as_json: bool) -> None:
    """Extract the path {a, delta, theta} from the two outer walls of the vessel in SOURCE.

    SOURCE is an image, a folder, a DICOM file or a video (one frame of it, --frame). The JSON
    has a_mm, delta_mm, theta_deg, turn, start_px, mm_per_px, a_std_mm, delta_std_mm,
    theta_std_deg and walls (a list of {radius_mm, center_px, rms_px, n_points, ...}).
    """
    from coast_vision.errors import CoastError, NoVesselFound
    from coast_vision.pipeline import _frame_title, estimate_path
    from coast_vision.walls import WallSettings

    start_xy = parse_xy(start, "--start")
    roi_v = parse_roi(roi)
    settings = walls_settings(settings_spec) or WallSettings()
    overridden = _overridden_spacing(source, mm_per_px)
    if overridden:  # before the work: a wrong spacing is a common reason for no path
        click.echo(f"warning: {overridden}", err=True)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            with command_line_errors():  # no spacing, an ROI or a start that misses this frame
                fr, est = estimate_path(source, frame=frame, start_px=start_xy,
                                        mm_per_px=mm_per_px, roi=roi_v, settings=settings,
                                        failure_overlay=overlay)
        except NoVesselFound as exc:
            if overlay:  # estimate_path drew what the stage found, and its message says so
                raise
            raise CoastError(f"{exc}; --overlay PNG draws what the stage found") from exc
        finally:
            for w in caught:
                click.echo(f"warning: {w.message}", err=True)
    title = _frame_title(fr)  # of the overlay, as estimate_path's failure overlay
    if overlay:
        from coast_vision.plots.walls import save_overlay, zoom_box

        # with an ROI, the overlay shows it (and a margin) scaled up: on the whole frame a
        # small ROI's walls and fits had no room beside the labels
        zoom = zoom_box(est.roi_px, fr.image.shape) if est.roi_px is not None else None
        try:
            save_overlay(overlay, fr.image, est, title=title, zoom_px=zoom)
        except (OSError, ValueError) as exc:
            raise CoastError(f"cannot write the overlay {overlay}: {exc}") from exc
    from coast_vision.walls import estimate_notes

    for note in estimate_notes(est):
        click.echo(f"warning: {note}", err=True)
    if as_json:
        d = est.to_dict()
        d.update(source=fr.source, frame=fr.index, mm_per_px_source=fr.mm_per_px_source)
        echo_json(d)
        return
    rows = [
        ("source", f"{fr.source}  frame {fr.index}"),
        ("mm/px", f"{fr.mm_per_px:.4f} (from {fr.mm_per_px_source})"),
        ("a", f"{_fmt(est.a_mm)} +- {_fmt(est.a_std_mm)} mm  (start {est.start_source}, on "
              f"the centreline at {est.start_px[0]:.1f},{est.start_px[1]:.1f} px)"),
        ("delta", f"{_fmt(est.delta_mm)} +- {_fmt(est.delta_std_mm)} mm"),
        ("theta", f"{_fmt(est.theta_deg)} +- {_fmt(est.theta_std_deg)} deg"
                  + ("  (at least: the bend runs off the view)" if est.bend_cut else "")),
        ("turn", est.turn),
        ("tangents", "  ".join(f"{x:.1f},{y:.1f}" for x, y in est.tangent_px) + " px"),
    ]
    for w in est.walls:
        rows.append((f"{w.side} wall", f"R {w.radius_mm:.2f} +- {w.radius_std_mm:.2f} mm, rms "
                                       f"{w.rms_px:.2f} px, {w.n_points} arc + "
                                       f"{w.n_line_points} line points"))
    if est.roi_px is not None:
        rows.append(("roi", ",".join(str(v) for v in est.roi_px) + " px (x0,y0,x1,y1)"))
    if est.vessel_fraction != settings.vessel_fraction:
        rows.append(("faint", f"walls read with vessel_fraction {est.vessel_fraction:g} (the "
                              "vessel's contrast fades: not readable at "
                              f"{settings.vessel_fraction:g})"))
    if est.blur_sigma_px != settings.blur_sigma_px:
        rows.append(("blur", f"{est.blur_sigma_px:g} px (soft wall edges: not readable at "
                             f"{settings.blur_sigma_px:g} px)"))
    if est.downsample > 1:
        rows.append(("scale", f"read at 1/{est.downsample} of the frame's resolution (its walls "
                              "could not be read at full resolution: soft edges many pixels "
                              "wide)"))
    if overlay:
        rows.append(("overlay", overlay))
    width = max(len(k) for k, _ in rows)
    for k, v in rows:
        click.echo(f"{k:<{width}}  {v}")


def _overridden_spacing(source: str, mm_per_px: float | None) -> str:
    """What to say when ``--mm-per-px`` overrides a file's own, different spacing (as coast
    batch says it on the row); "" otherwise. Only a file is asked (a folder's files may differ
    from one another); its header only, and what reading it warns is left to the reading."""
    import warnings
    from pathlib import Path

    from coast_vision.errors import CoastError
    from coast_vision.frames import probe

    if mm_per_px is None or not Path(source).is_file():
        return ""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            info = probe(source)
        except CoastError:  # the reading says what is wrong with the file
            return ""
    own = info.mm_per_px
    if own and abs(mm_per_px / own - 1.0) > 0.01:
        return (f"--mm-per-px {mm_per_px:g} overrides the file's {own:g} mm/px (its "
                f"{info.mm_per_px_source})")
    return ""
