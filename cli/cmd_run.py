"""``coast run RECIPE SOURCE --out DIR``: run a pipeline recipe (the main job) on one source."""

from __future__ import annotations

import warnings

import click

from coast_vision.cli._common import (
    FiniteFloatRange,
    command_line_errors,
    echo_json,
    parse_roi,
    parse_xy,
    progress,
)


@click.command("run")
@click.argument("recipe")
@click.argument("source")
@click.option(
    "--out",
    "out_dir",
    required=True,
    type=click.Path(file_okay=False),
    help="Folder for path.json, overlay.png, plan.csv, plan.json, plan.png.",
)
@click.option("--start", default=None, metavar="X,Y",
              help="Path start X,Y [px] (wins over the recipe).")
@click.option(
    "--mm-per-px",
    type=FiniteFloatRange(min=0.0, min_open=True),
    default=None,
    help="Pixel spacing (wins over the recipe and the file).",
)
@click.option(
    "--roi",
    default=None,
    metavar="X0,Y0,X1,Y1",
    help="Only analyse this rectangle of the frame [px] (wins over the recipe).",
)
@click.option(
    "--frame",
    type=int,
    default=None,
    help="Frame index in SOURCE, negative from the end (wins over the recipe).",
)
@click.option(
    "--mechanism",
    type=click.Path(exists=True, dir_okay=False),
    default=None,
    help="Mechanism file (wins over the recipe's).",
)
@click.option(
    "--rolled/--not-rolled",
    default=None,
    help="The wire was rolled 180 deg: it bends away from notch_side (or not); either wins "
    "over the recipe's [plan] rolled.",
)
@click.option("--json", "as_json", is_flag=True, help="Print what was done as JSON.")
def command(recipe, source, out_dir, start, mm_per_px, roi, frame, mechanism, rolled,
            as_json) -> None:
    """Run RECIPE (an installed name, see `coast pipelines`, or a .toml file) on SOURCE.

    For aorta_to_plan: C-arm frame -> walls -> path {a, delta, theta} -> FTL plan. Progress on
    stderr; the files written on stdout.
    """
    from coast_vision.pipeline import run_recipe

    roi_v = parse_roi(roi)
    start_xy = parse_xy(start)
    # no spacing, or an ROI or a start that misses the frame: the option is named when it was
    # given here (else the value came from the recipe's [ingest])
    with command_line_errors(roi_hint="--roi" if roi_v else None,
                             start_hint="--start" if start_xy else None), \
            warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")  # files skipped in a folder: said as `coast walls` does
        try:
            res = run_recipe(
                recipe,
                source,
                out_dir,
                start_px=start_xy,
                mm_per_px=mm_per_px,
                roi=roi_v,
                frame=frame,
                mechanism=mechanism,
                rolled=rolled,
                progress=progress,
            )
        finally:
            for w in caught:
                click.echo(f"warning: {w.message}", err=True)
    if as_json:
        echo_json(res.to_dict())
        return
    _report(res)


def _report(res) -> None:
    est, plan = res.estimate, res.plan
    pred = plan.meta["predicted"]
    click.echo(
        f"path: a = {est.a_mm:.2f} mm, delta = {est.delta_mm:.2f} mm, "
        f"theta {'>=' if est.bend_cut else '='} {est.theta_deg:.2f} deg, turn {est.turn}"
        + ("  (theta a lower bound: the bend runs off the view)" if est.bend_cut else "")
        + ("  (entry a guess: the path may be reversed)" if est.entry_guessed else "")
    )
    click.echo(
        f"plan: {plan.n} rows, {plan.duration_s:.2f} s, strategy "
        f"{plan.meta['strategy']['name']}; predicted max tip deviation "
        f"{pred['conforming']['max_deviation_mm']:.3f} mm conforming, "
        f"{pred['free']['max_deviation_mm']:.2f} mm free space"
    )
    for name, path in res.files.items():
        click.echo(f"wrote {name:<12} {path}")
