"""``coast demo``: the main job on the bundled sample of the seed's path."""

from __future__ import annotations

import json
import time

import click

from coast_vision.cli._common import echo_json, progress


@click.command("demo")
@click.option(
    "--out",
    "out_dir",
    default="demo_out",
    show_default=True,
    type=click.Path(file_okay=False),
    help="Folder for the five output files.",
)
@click.option("--json", "as_json", is_flag=True, help="Print what was done as JSON.")
def command(out_dir: str, as_json: bool) -> None:
    """Run aorta_to_plan on the bundled C-arm sample of the seed's path {40 mm, 159.6 mm,
    40.45 deg} (start point and mm/px from its truth JSON) and say what it wrote where."""
    from coast_vision.pipeline import demo_inputs, run_demo

    from .cmd_run import _report

    t0 = time.perf_counter()
    png, start, mm = demo_inputs()
    progress(f"demo: {png} (start {start[0]:.1f},{start[1]:.1f} px and {mm:g} mm/px from its "
             f"truth JSON, {png.with_suffix('.json').name})")
    res = run_demo(out_dir, progress=progress)
    elapsed = time.perf_counter() - t0
    if as_json:
        echo_json({**res.to_dict(), "elapsed_s": elapsed})
        return
    t = json.loads(png.with_suffix(".json").read_text(encoding="utf-8"))
    click.echo(
        f"sample truth: a = {t['a_mm']:g} mm, delta = {t['delta_mm']:g} mm, "
        f"theta = {t['theta_deg']:g} deg, turn {t['turn']}"
    )
    _report(res)
    click.echo(
        f"done in {elapsed:.1f} s; open {res.files['plan.png']} and {res.files['overlay.png']}"
    )
