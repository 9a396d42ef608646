"""``coast calibrate checkerboard IMAGES... --square-mm S --out camera.toml``: calibration."""

from __future__ import annotations

import warnings

import click

from coast_vision.calibration import SQUARE_MM_RANGE
from coast_vision.cli._common import FiniteFloatRange, echo_json, nonempty_name, progress


def _parse_pattern(value: str) -> tuple[int, int]:
    try:
        cols, rows = (int(v) for v in value.lower().split("x"))
    except ValueError:
        raise click.BadParameter(  # noqa: B904 - a usage error, not a chained failure
            f"expected COLSxROWS inner corners, e.g. 9x6, got {value!r}", param_hint="--pattern"
        )
    if cols < 2 or rows < 2:
        raise click.BadParameter(
            f"at least 2x2 inner corners, got {value!r}", param_hint="--pattern"
        )
    return cols, rows


@click.group("calibrate")
def command() -> None:
    """Calibrate the top-view camera (lens distortion and mm per pixel)."""


@command.command("checkerboard")
@click.argument("images", nargs=-1, required=True)
@click.option(
    "--square-mm",
    type=FiniteFloatRange(min=SQUARE_MM_RANGE[0], max=SQUARE_MM_RANGE[1]),
    required=True,
    help="Side of one checkerboard square (mm).",
)
@click.option(
    "--pattern",
    default="9x6",
    show_default=True,
    help="Inner corners COLSxROWS (squares minus one per row and per column).",
)
@click.option(
    "--reference",
    type=click.IntRange(min=0),
    default=0,
    show_default=True,
    help="Index (from 0) of the view whose board lies in the wire's plane (sets mm/px).",
)
@click.option(
    "--out",
    "out",
    type=click.Path(dir_okay=False),
    required=True,
    callback=nonempty_name("camera.toml"),
    help="Calibration TOML to write (use it with --calibration).",
)
@click.option("--json", "as_json", is_flag=True, help="Print the calibration as JSON on stdout.")
def checkerboard(images, square_mm, pattern, reference, out, as_json) -> None:
    """Calibrate from checkerboard views IMAGES (files or folders, in order).

    OpenCV finds the inner corners and fits the intrinsics and distortion (k1, k2, p1, p2, k3);
    mm/px is measured in the plane of the reference view's board (the first view unless
    --reference): lay the board where the wire bends for that view.
    """
    from coast_vision.calibration import calibrate_checkerboard, save_calibration
    from coast_vision.frames import read_frames
    from coast_vision.io import check_output_paths

    pat = _parse_pattern(pattern)
    check_output_paths([out])  # before any work
    views, names = [], []
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        for src in images:
            for fr in read_frames(src):
                views.append(fr.image)
                names.append(f"{fr.source}[{fr.index}]" if fr.source else f"{src}[{fr.index}]")
    for w in caught:
        progress(f"warning: {w.message}")
    progress(f"{len(views)} views read")
    if views and reference >= len(views):
        raise click.BadParameter(
            f"view {reference} is out of range: {len(views)} views were read, numbered 0.."
            f"{len(views) - 1}", param_hint="--reference"
        )
    calib = calibrate_checkerboard(views, square_mm=square_mm, pattern=pat, reference=reference)
    for i in calib.skipped:
        progress(f"board not found in {names[i]} (skipped)")
    save_calibration(out, calib)
    progress(f"calibration written to {out}")
    if calib.mm_per_px_anisotropy > 0.02:
        progress(
            f"warning: the reference board looks tilted ({calib.mm_per_px_anisotropy:.1%} "
            "difference of scale along x and y); mm/px is their geometric mean"
        )
    if as_json:
        echo_json(calib.to_dict())
        return
    k = calib.camera_matrix
    click.echo(f"views used     {calib.n_views} of {len(views)}")
    click.echo(f"rms            {calib.rms_px:.4f} px (reprojection)")
    click.echo(
        f"focal          fx {k[0][0]:.2f}, fy {k[1][1]:.2f} px; "
        f"centre ({k[0][2]:.2f}, {k[1][2]:.2f})"
    )
    click.echo(
        "distortion     "
        + ", ".join(
            f"{n} {v:+.5f}"
            for n, v in zip(("k1", "k2", "p1", "p2", "k3"), calib.dist_coeffs, strict=False)
        )
    )
    click.echo(
        f"mm/px          {calib.mm_per_px:.6f} (board plane of view {reference}, undistorted)"
    )
