"""``coast discrepancy``: where model and measurements disagree, and which effect is missing."""

from __future__ import annotations

import warnings

import click

from coast_vision.cli._common import (
    FiniteFloatRange,
    command_line_errors,
    echo_json,
    nonempty_name,
    progress,
)
from coast_vision.errors import CoastError


def _names(value: str | None, what: str) -> tuple[str, ...] | None:
    if value is None:
        return None
    out = tuple(v.strip() for v in value.split(",") if v.strip())
    if not out:
        raise click.BadParameter(f"expected a comma-separated list of {what}")
    return out


@click.command("discrepancy")
@click.argument("data", required=False, type=click.Path(dir_okay=False))
@click.option(
    "--base",
    default="seed-eq1",
    show_default=True,
    help="Base model: seed-eq1 (Eq. 1, no friction), seed-eq4 (packaged Eq. 4) or a PARAMS.toml.",
)
@click.option(
    "--noise-per-m",
    type=FiniteFloatRange(min=0.0, min_open=True),
    default=None,
    help="Curvature noise level [1/m]; wins over the data's own (replicate trials, a "
    "kappa_std_per_m column, the scatter within sweeps).",
)
@click.option(
    "--report",
    "report_dir",
    type=click.Path(file_okay=False),
    default=None,
    callback=nonempty_name("report", "folder"),
    help="Write report.json, report.md, groups.csv, residuals.csv and figures to this folder.",
)
@click.option("--json", "as_json", is_flag=True, help="Print the report as JSON on stdout.")
@click.option(
    "--frames", "frames_source", default=None, help="Camera frames (file, folder, video)."
)
@click.option(
    "--log",
    "log_path",
    type=click.Path(dir_okay=False),
    default=None,
    help="Command log CSV for --frames: frame, x_t_mm, x_b_mm, x_d_mm[, direction, trial].",
)
@click.option(
    "--mm-per-px",
    type=FiniteFloatRange(min=0.0, min_open=True),
    default=None,
    help="Pixel spacing of the camera frames (mm per pixel).",
)
@click.option(
    "--candidates",
    default=None,
    help="Comma-separated candidate effects to try (default: all not in the base).",
)
@click.option(
    "--free",
    default=None,
    help="Comma-separated base keys refitted at every step (eta, mu_inn, mu_poly, "
    "kappa_pc_per_m); default: those of the effects the base contains.",
)
@click.option(
    "--no-limits",
    is_flag=True,
    help="Do not check the measurements against the packaged mechanism limits.",
)
def command(
    data: str | None,
    base: str,
    noise_per_m: float | None,
    report_dir: str | None,
    as_json: bool,
    frames_source: str | None,
    log_path: str | None,
    mm_per_px: float | None,
    candidates: str | None,
    free: str | None,
    no_limits: bool,
) -> None:
    """Diagnose DATA.csv (or --frames SOURCE --log COMMANDS.csv) against a base model.

    Residuals of the base model, where they disagree (sentences with 95 % CIs), then greedy
    forward selection of named candidate effects, each scored by cross-validation over whole
    sweeps and BIC and added only above a noise-tied threshold; confounded candidates are named
    with a measurement that would separate them.

    JSON keys: effects_added, rmse_before_per_m, rmse_after_per_m, noise_per_m, noise_source,
    steps (effect, rmse_per_m, score, params), where, confounded, groups.
    """
    from coast_vision import discrepancy as D
    from coast_vision.measurements import load_measurements

    if (data is None) == (frames_source is None):
        raise click.UsageError("give either DATA.csv or --frames SOURCE --log COMMANDS.csv")
    if frames_source is not None and log_path is None:
        raise click.UsageError("--frames needs --log COMMANDS.csv (frame, x_t_mm, x_b_mm, x_d_mm)")
    if data is not None and log_path is not None:
        raise click.UsageError("--log goes with --frames, not with DATA.csv")
    if report_dir is not None:  # before any work: where the report's files go
        from pathlib import Path

        from coast_vision.io import check_output_paths

        check_output_paths([Path(report_dir) / name for name in D.REPORT_FILES])
    cand = _names(candidates, "effect names")
    settings = D.DiscrepancySettings(candidates=cand or ())
    free_keys = _names(free, "base keys")

    if data is not None:
        meas = load_measurements(data, limits=False if no_limits else None)
        progress(f"{meas.n} measurements from {data}")
    else:
        from coast_vision.frames import read_frames

        log = D.read_command_log(log_path)
        progress(f"{len(log['frame'])} commands from {log_path}; measuring the tip per frame")
        unread: set[int] = set()

        def said(items):  # a frame that cannot be read is said and dropped, not the run's end
            for it in items:
                if isinstance(it, CoastError):
                    unread.add(it.index)
                    progress(f"frame {it.index}: cannot be read, skipped: {it}")
                yield it

        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            frames = said(read_frames(frames_source, mm_per_px=mm_per_px, on_error="yield"))

            def on_frame(idx, kappa):
                if kappa is None and idx not in unread:
                    progress(f"frame {idx}: no wire found, skipped")

            with command_line_errors(roi_hint=None, start_hint=None):  # no spacing: exit 2
                meas = D.measurements_from_frames(frames, log, mm_per_px=mm_per_px,
                                                  on_frame=on_frame)
        for w in caught:
            click.echo(f"warning: {w.message}", err=True)
        progress(f"{meas.n} frames measured")
    progress(f"diagnosing against {base} ...")
    rep = D.diagnose(meas, base=base, noise_per_m=noise_per_m, free=free_keys, settings=settings)
    if report_dir is not None:
        files = D.write_report(rep, report_dir)
        progress(f"report: {len(files)} files in {report_dir}")
    if as_json:
        echo_json(rep.to_dict())
        return
    click.echo(D.report_markdown(rep), nl=False)
