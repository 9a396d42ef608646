"""``coast plan``: a follow-the-leader plan from {a, delta, theta}, a path file or a frame."""

from __future__ import annotations

from pathlib import Path as FsPath

import click

from coast_vision.cli._common import (
    FiniteFloatRange,
    command_line_errors,
    echo_json,
    figure_path,
    nonempty_name,
    parse_roi,
    parse_xy,
    progress,
)
from coast_vision.planner import STRATEGIES


@click.command("plan")
@click.option("--a", "a_mm", type=FiniteFloatRange(min=0.0), help="Straight length a [mm].")
@click.option(
    "--delta",
    "delta_mm",
    type=FiniteFloatRange(min=0.0, min_open=True),
    help="Arc radius delta [mm].",
)
@click.option(
    "--theta",
    "theta_deg",
    type=FiniteFloatRange(0.0, 360.0, min_open=True, max_open=True),
    help="Arc angle theta [deg].",
)
@click.option(
    "--turn",
    type=click.Choice(["left", "right"]),
    help="Screen turn along the direction of travel.",
)
@click.option(
    "--path",
    "path_file",
    type=click.Path(dir_okay=False),
    help="Path file (.toml with [[segment]] tables, or .json; also a walls path.json).",
)
@click.option(
    "--from-image",
    "frame_file",
    type=click.Path(),
    help="C-arm frame (image, DICOM, folder, video): walls stage, then planner.",
)
@click.option("--start", "start", default=None, metavar="X,Y",
              help="With --from-image: path start X,Y [px].")
@click.option("--roi", "roi", default=None, metavar="X0,Y0,X1,Y1",
              help="With --from-image: only analyse this rectangle (pixels), as coast walls.")
@click.option(
    "--mm-per-px",
    type=FiniteFloatRange(min=0.0, min_open=True),
    default=None,
    help="With --from-image: pixel spacing (wins over the file's).",
)
@click.option(
    "--frame",
    "frame_index",
    type=int,
    default=0,
    show_default=True,
    help="With --from-image: frame index.",
)
@click.option(
    "--out",
    "out",
    required=True,
    type=click.Path(dir_okay=False),
    callback=nonempty_name("plan.csv"),
    help="Plan CSV to write; the JSON sidecar goes beside it (same name, .json).",
)
@click.option(
    "--mechanism",
    type=click.Path(exists=True, dir_okay=False),
    default=None,
    help="Mechanism file (model, limits, transmissions, notch side); default packaged.",
)
@click.option(
    "--rate-hz",
    type=FiniteFloatRange(min=0.0, min_open=True),
    default=None,
    help="Rows per second [default 20].",
)
@click.option(
    "--x-d-start",
    "x_d_start_mm",
    type=FiniteFloatRange(min=0.0),
    default=None,
    help="X_d [mm] with the tip at the path's start [default 0].",
)
@click.option(
    "--strategy",
    type=click.Choice(STRATEGIES),
    default=None,
    help="Arcs longer than the bending segment: hold X_b at its limit and kappa at 1/delta "
    "(on path in a vessel), track_free (free-space tip kept on the centreline), or error.",
)
@click.option(
    "--rolled",
    is_flag=True,
    help="The wire was rolled 180 deg: it bends away from the file's notch_side.",
)
@click.option("--counts", is_flag=True, help="Add motor-count columns to the CSV.")
@click.option(
    "--plot",
    "plot",
    type=click.Path(dir_okay=False),
    default=None,
    callback=figure_path("plan.png"),
    help="Write the plan figure (axes vs time, path with predicted tip) here (.png, .svg or "
    ".pdf).",
)
@click.option("--json", "as_json", is_flag=True, help="Print the plan summary as JSON.")
def command(
    a_mm,
    delta_mm,
    theta_deg,
    turn,
    path_file,
    frame_file,
    start,
    roi,
    mm_per_px,
    frame_index,
    out,
    mechanism,
    rate_hz,
    x_d_start_mm,
    strategy,
    rolled,
    counts,
    plot,
    as_json,
) -> None:
    """Plan X_t, X_b, X_d to follow a path (follow-the-leader), within the mechanism's limits.

    Give the path one way: --a/--delta/--theta/--turn (the seed's {a, delta, theta}), --path FILE,
    or --from-image FRAME [--start X,Y] [--mm-per-px F]. Writes OUT (CSV: t_s, x_t_mm, x_b_mm,
    x_d_mm, kappa_target_per_m, phase) and its JSON sidecar. A path the mechanism cannot follow
    exits 1 with the axis, where and by how much; nothing is clipped.
    """
    from coast_vision import model
    from coast_vision.pipeline import check_output_paths, render_plan_files, write_outputs
    from coast_vision.planner import Path, file_sha256, load_path, plan_ftl, simulate_plan

    given = [
        a_mm is not None or delta_mm is not None or theta_deg is not None or turn is not None,
        path_file is not None,
        frame_file is not None,
    ]
    if sum(given) != 1:
        raise click.UsageError(
            "give the path exactly one way: --a/--delta/--theta/--turn, --path FILE, or "
            "--from-image FRAME"
        )
    if (start is not None or mm_per_px is not None or roi is not None) and frame_file is None:
        raise click.UsageError("--start, --roi and --mm-per-px go with --from-image")
    roi_t = parse_roi(roi)
    out_p = FsPath(out)
    side = out_p.with_suffix(".json")
    if side == out_p:
        raise click.BadParameter("the plan CSV must not end in .json", param_hint="--out")
    if plot is not None and FsPath(plot).absolute() in (out_p.absolute(), side.absolute()):
        raise click.BadParameter(f"{plot} is also the plan's CSV or JSON; give another name",
                                 param_hint="--plot")
    # before any work: where the files go (all are written, or none) and the mechanism
    targets = [out_p, side] + ([FsPath(plot)] if plot is not None else [])
    check_output_paths(targets)
    mech = model.load_mechanism(mechanism)
    mech_file = mechanism or str(model.default_mechanism_path())

    inputs: dict = {}
    est = None
    if given[0]:
        missing = [
            n
            for n, v in (
                ("--a", a_mm),
                ("--delta", delta_mm),
                ("--theta", theta_deg),
                ("--turn", turn),
            )
            if v is None
        ]
        if missing:
            raise click.UsageError(f"missing {', '.join(missing)} (all four give the path)")
        path = Path.from_params(a_mm, delta_mm, theta_deg, turn, source="command line")
        inputs["path"] = {"a_mm": a_mm, "delta_mm": delta_mm, "theta_deg": theta_deg, "turn": turn}
    elif given[1]:
        path = load_path(path_file)
        inputs["path"] = {"file": str(path_file), "sha256": file_sha256(path_file)}
    else:
        from coast_vision.pipeline import estimate_path, estimate_record

        with command_line_errors():  # no spacing, or a start that misses this frame
            frame, est = estimate_path(
                frame_file,
                frame=frame_index,
                start_px=parse_xy(start),
                mm_per_px=mm_per_px,
                roi=roi_t,
                progress=progress,
            )
        path = Path.from_estimate(est, source=f"walls on {frame.source} frame {frame.index}")
        src = FsPath(str(frame.source))
        inputs["source"] = {
            "file": str(frame.source),
            "frame": frame.index,
            "sha256": file_sha256(src) if src.is_file() else None,
        }
        inputs["mm_per_px"] = est.mm_per_px
        inputs["mm_per_px_source"] = frame.mm_per_px_source
        inputs["path_estimate"] = estimate_record(est)

    inputs["mechanism"] = {"file": str(mech_file), "sha256": file_sha256(mech_file)}
    kw = {
        k: v
        for k, v in (("rate_hz", rate_hz), ("x_d_start_mm", x_d_start_mm), ("strategy", strategy))
        if v is not None
    }
    if rolled:
        kw["rolled"] = True
    plan = plan_ftl(path, mech, **kw)
    # every file rendered first, then all written (or, on an error, none left)
    sims = {b: simulate_plan(plan, body=b) for b in ("conforming", "free")} if plot else None
    write_outputs(render_plan_files(plan, out_p, side, inputs=inputs, counts=counts,
                                    plot_file=plot, sims=sims))
    files = {"csv": str(out_p), "json": str(side)}
    if plot:
        files["plot"] = str(plot)
    notes = []
    if est is not None:
        from coast_vision.pipeline import estimate_summary, plan_notes

        notes = plan_notes(est)
        for note in notes:
            click.echo(f"warning: the plan: {note}", err=True)
    for note in plan.meta.get("warnings", ()):
        click.echo(f"warning: the plan: {note}", err=True)
    if as_json:
        extra = {"path_estimate": estimate_summary(est)} if est is not None else {}
        echo_json({"files": files, **extra, **plan.to_dict()})
        return
    pred = plan.meta["predicted"]
    click.echo(
        f"plan: {plan.n} rows at {plan.settings.rate_hz:g} Hz, {plan.duration_s:.2f} s, "
        f"path {path.length_mm:.1f} mm, strategy {plan.meta['strategy']['name']}"
    )
    for body in ("conforming", "free"):
        p = pred[body]
        click.echo(
            f"  predicted tip, {body:<10}: max deviation {p['max_deviation_mm']:.3f} mm, "
            f"RMS {p['rms_deviation_mm']:.3f} mm, heading error "
            f"{p['max_heading_error_deg']:.2f} deg"
        )
    for b in plan.meta["strategy"]["arcs_beyond_limit"]:
        click.echo(
            f"  note: segment {b['segment']} arc is {b['arc_length_mm']:.1f} mm, "
            f"{b['beyond_mm']:.1f} mm beyond the longest bending segment (X_b held)"
        )
    for k, v in files.items():
        click.echo(f"wrote {k}: {v}")
