"""``coast info SOURCE``: what a source holds, before processing it."""

from __future__ import annotations

import warnings

import click

from coast_vision.cli._common import FiniteFloatRange, echo_json
from coast_vision.frames import probe


def _fmt_mm(mm_per_px: float | None, source: str) -> str:
    if mm_per_px is None:
        return "unknown (give --mm-per-px to stages that need millimetres)"
    return f"{mm_per_px:.4f} mm/px (from {source})"


def _fmt_time(frame_time_s: float | None) -> str:
    if frame_time_s is None:
        return "unknown (frame times are frame indices)"
    return f"{frame_time_s:.4f} s ({1.0 / frame_time_s:.3g} frames/s)"


@click.command("info")
@click.argument("source")
@click.option("--json", "as_json", is_flag=True, help="Print the facts as JSON on stdout.")
@click.option(
    "--mm-per-px",
    type=FiniteFloatRange(min=0.0, min_open=True),
    default=None,
    help="Pixel spacing to use instead of the file's (mm per pixel).",
)
def command(source: str, as_json: bool, mm_per_px: float | None) -> None:
    """Describe SOURCE: frames, size, dtype, mm/px and its origin, frame time, modality.

    SOURCE is an image (PNG, JPEG, BMP, PGM, TIFF stack), a folder of images, a DICOM file, a
    video file, or camera:N for a live device. Files skipped in a folder are listed on stderr.
    JSON keys: frames, width, height, dtype, mm_per_px, mm_per_px_source, frame_time_s, modality.
    """
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        info = probe(source, mm_per_px=mm_per_px)
    for w in caught:
        click.echo(f"warning: {w.message}", err=True)
    if as_json:
        echo_json(info.to_dict())
        return
    frames = "live (until stopped)" if info.frames is None else str(info.frames)
    rows = [
        ("source", info.source or source),
        ("kind", info.kind),
        ("frames", frames),
        ("size", f"{info.width} x {info.height} px (width x height)"),
        ("dtype", info.dtype),
        ("mm/px", _fmt_mm(info.mm_per_px, info.mm_per_px_source)),
        ("frame time", _fmt_time(info.frame_time_s)),
        ("modality", info.modality or "unknown"),
    ]
    rows += list(info.details)
    width = max(len(k) for k, _ in rows)
    for key, value in rows:
        click.echo(f"{key:<{width}}  {value}")
