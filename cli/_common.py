"""Helpers shared by the commands: option parsing and output formatting (no algorithms)."""

from __future__ import annotations

import contextlib
import json
import math
from collections.abc import Iterator
from typing import Any

import click


class FiniteFloatRange(click.FloatRange):
    """``click.FloatRange`` that also refuses nan and inf (which pass its bounds: every
    comparison with nan is false), so that ``--mm-per-px nan`` is a usage error (exit 2), not
    a run in which every frame fails."""

    def convert(self, value, param, ctx):
        rv = super().convert(value, param, ctx)
        if not math.isfinite(rv):
            self.fail(f"{value!r} is not a finite number", param, ctx)
        return rv

    def _describe_range(self) -> str:
        # without bounds click's own reads "x<=None" in --help
        if self.min is None and self.max is None:
            return "finite"
        return super()._describe_range()


def nonempty_name(example: str, what: str = "file"):
    """A click callback for an output option: an empty (or blank) name is a usage error
    before any work, with ``example`` as what to give (an empty name named the current folder:
    a traceback after the work, or files written into it)."""

    def check(ctx, param, value: str | None) -> str | None:
        if value is not None and not value.strip():
            raise click.BadParameter(f"an empty {what} name; give e.g. {example}", ctx, param)
        return value

    return check


#: The formats of the figures a command writes with matplotlib (``coast plan --plot``, ``coast
#: model plot --out``), by suffix; as coast_vision.pipeline.PLOT_SUFFIXES, which is not imported
#: here so that `coast --help` stays quick
FIGURE_SUFFIXES = (".png", ".svg", ".pdf")


def figure_path(example: str):
    """A click callback for a figure option: refused before any work when empty or not ending
    in one of :data:`FIGURE_SUFFIXES` (another suffix was a ValueError after the drawing)."""

    def check(ctx, param, value: str | None) -> str | None:
        if nonempty_name(example)(ctx, param, value) is None:
            return None
        import os

        if os.path.splitext(value)[1].lower() not in FIGURE_SUFFIXES:
            raise click.BadParameter(
                f"{value!r}: the figure is written as PNG, SVG or PDF by its suffix; give a "
                ".png, .svg or .pdf name", ctx, param)
        return value

    return check


def check_image_path(ctx, param, value: str | None) -> str | None:
    """A click callback for an output image option (``--overlay``): refused before any work
    when OpenCV has no encoder for its suffix (a file without a suffix is written as PNG)."""
    if nonempty_name("overlay.png")(ctx, param, value) is None:
        return None
    import os

    import cv2

    suffix = os.path.splitext(value)[1]
    if not cv2.haveImageWriter(value if suffix else value + ".png"):
        raise click.BadParameter(f"OpenCV cannot write {suffix!r} files; give a .png (or .jpg, "
                                 ".tif, .webp) name", ctx, param)
    return value


def parse_xy(value: str | None, name: str = "--start") -> tuple[float, float] | None:
    """Parse ``"X,Y"`` (pixels, y down) into a tuple; a bad value is a usage error (exit 2)."""
    if value is None:
        return None
    try:
        x, y = (float(v) for v in value.split(","))
    except ValueError:
        raise click.BadParameter(
            f"expected X,Y in pixels, got {value!r}", param_hint=name
        ) from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise click.BadParameter(f"expected finite X,Y in pixels, got {value!r}", param_hint=name)
    return (x, y)


def parse_floats(
    value: str | None, n: int | None = None, name: str = ""
) -> tuple[float, ...] | None:
    """Parse a comma-separated list of numbers (``n`` of them when given)."""
    if value is None:
        return None
    try:
        out = tuple(float(v) for v in value.split(",") if v.strip())
    except ValueError:
        raise click.BadParameter(
            f"expected comma-separated numbers, got {value!r}", param_hint=name
        ) from None
    if not all(math.isfinite(v) for v in out):
        raise click.BadParameter(f"expected finite numbers, got {value!r}", param_hint=name)
    if n is not None and len(out) != n:
        raise click.BadParameter(
            f"expected {n} comma-separated numbers, got {value!r}", param_hint=name
        )
    return out


def parse_roi(value: str | None) -> tuple[int, int, int, int] | None:
    """Parse ``--roi X0,Y0,X1,Y1`` (pixels, y down; rounded to whole pixels) with X0 < X1 and
    Y0 < Y1; a bad value is a usage error (exit 2)."""
    v = parse_floats(value, 4, "--roi")
    if v is None:
        return None
    if not (v[0] < v[2] and v[1] < v[3]):
        raise click.BadParameter("expected X0<X1 and Y0<Y1", param_hint="--roi")
    return tuple(int(round(x)) for x in v)  # type: ignore[return-value]


@contextlib.contextmanager
def command_line_errors(*, roi_hint: str | None = "--roi",
                        start_hint: str | None = "--start") -> Iterator[None]:
    """What reading a frame finds wrong with the command line itself, as usage errors (exit 2,
    as for a bad option) with the stage's message: a frame without pixel spacing
    (:class:`~coast_vision.errors.SpacingMissing`), an ROI or a start point that misses the
    frame. ``roi_hint`` / ``start_hint``: the option to name; None: the value came from a
    recipe's ``[ingest]``, and the error (exit 1) says so instead of showing the usage."""
    from coast_vision.errors import CoastError, RoiError, SpacingMissing, StartPointError

    try:
        yield
    except SpacingMissing as exc:
        raise click.UsageError(str(exc)) from exc
    except (RoiError, StartPointError) as exc:
        hint = roi_hint if isinstance(exc, RoiError) else start_hint
        if hint is None:  # the recipe's value, not the command line's: exit 1, named there
            key = "roi" if isinstance(exc, RoiError) else "start_px"
            raise CoastError(f"{exc} (the recipe's [ingest] {key}: fix it there, or give "
                             f"--{'roi' if key == 'roi' else 'start'} to override it)") from exc
        raise click.BadParameter(str(exc), param_hint=hint) from exc


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v) for v in obj]
    if hasattr(obj, "tolist"):
        return _jsonable(obj.tolist())
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def echo_json(obj: Any) -> None:
    """Print ``obj`` as JSON on stdout (numpy values converted, non-finite floats as null)."""
    click.echo(json.dumps(_jsonable(obj), indent=2))


def progress(message: str) -> None:
    """A progress line on stderr (stages never print; the CLI does)."""
    click.echo(message, err=True)


def walls_settings_option(func):
    """``--settings TOML|RECIPE``: the wall stage's settings from a TOML file or an installed
    recipe's ``[walls]`` table (``coast pipelines`` lists them); the value is the raw spec."""
    return click.option(
        "--settings", "settings_spec", default=None, metavar="TOML|RECIPE",
        help="WallSettings from a TOML file (its [walls] table, or top-level keys) or from an "
             "installed recipe by name (see `coast pipelines`; tube_phantom: thin phantom "
             "tubes, docs/real_frames.md).")(func)


def walls_settings(spec: str | None):
    """The :class:`~coast_vision.walls.WallSettings` that ``--settings`` names (None without
    it), keys checked once, the file named in the error; a missing file or recipe, or an
    unknown key, raises :class:`~coast_vision.errors.SettingsError` (exit 1 with its message)."""
    if spec is None:
        return None
    from coast_vision.pipeline import load_settings_table
    from coast_vision.settings import settings_from_mapping
    from coast_vision.walls import WallSettings

    return settings_from_mapping(WallSettings, load_settings_table(spec, "walls"),
                                 where=f"{spec} [walls]")
