"""``coast model``: the bending-joint model (stroke, curvature, tables, Fig. 5 curves, fit)."""

from __future__ import annotations

import csv
import io
import math
import tempfile
from pathlib import Path

import click

from coast_vision.cli._common import (
    FiniteFloatRange,
    echo_json,
    figure_path,
    nonempty_name,
    parse_floats,
    progress,
)

_PARAMS_HELP = (
    "Model parameters: a TOML file with a [model] table (mechanism file) or the keys at top level "
    "(a fitted-params file). Default: the packaged mechanism.toml."
)


def _warn_past_limits(mech, values, *, rows: bool = False) -> None:
    """A ``warning:`` line on stderr for each axis with a value above the mechanism's max, and
    for a stroke below its min.

    These are model evaluations, not commands to the hardware, so they are made all the same.
    Below the min, x_b and x_d are refused by the model and a stroke is slack (kappa_pc).

    Parameters
    ----------
    mech : coast_vision.model.Mechanism
    values : mapping of str to float or array
        Keyed by axis ("x_t", "x_b", "x_d"); NaN (a table's empty cell) is skipped.
    rows : bool
        The values are a table's columns: one line per axis with the rows counted.
    """
    import numpy as np

    for axis, v in values.items():
        lim = mech.limits[axis]
        v = np.atleast_1d(np.asarray(v, dtype=float))
        below = np.flatnonzero(v < lim.min_mm) if axis == "x_t" else np.zeros(0, int)
        if below.size:  # (it printed the pre-curvature, 0 by default, and said nothing)
            at = (f"in {below.size} row{'s' if below.size > 1 else ''} (first row "
                  f"{below[0] + 1}: {v[below[0]]:g} mm)" if rows else f"= {v[below[0]]:g} mm")
            progress(f"warning: x_t {at} is below the mechanism's x_t min {lim.min_mm:g} mm: "
                     "the tendon is slack there, and the curvature is the wire's "
                     "pre-curvature (kappa_pc_per_m)")
        above = np.flatnonzero(v > lim.max_mm)
        if not above.size:
            continue
        limit = f"the mechanism's {axis} max {lim.max_mm:g} mm ([limits.{axis}] max_mm)"
        if rows:
            n = above.size
            what = (f"{axis}_mm above {limit} in {n} row{'s' if n > 1 else ''} (first row "
                    f"{above[0] + 1}: {v[above[0]]:g} mm)")
        else:
            what = f"{axis} = {v[0]:g} mm is above {limit}"
        progress(f"warning: {what}; the model is evaluated there all the same")


def _write_or_say(write, names: str) -> None:
    """Run ``write()``; an OSError (a full disk, ...) becomes an OutputWriteError naming
    ``names`` (for a writer that is not :func:`coast_vision.io.write_outputs`)."""
    from coast_vision.errors import OutputWriteError

    try:
        write()
    except OSError as exc:
        raise OutputWriteError(f"cannot write {names}: {exc.strerror or exc}") from None


def _model_options(f):
    f = click.option(
        "--set",
        "sets",
        multiple=True,
        metavar="KEY=VALUE",
        help="Override one parameter (repeatable), e.g. --set eta=1.004.",
    )(f)
    f = click.option(
        "--params", "params_file", type=click.Path(dir_okay=False), default=None, help=_PARAMS_HELP
    )(f)
    return f


def _point_options(f):
    """--xb, --xd, the model options and --json: shared by `model stroke` and `model curvature`."""
    f = click.option(
        "--json",
        "as_json",
        is_flag=True,
        help="Print JSON with the friction factor and the geometric and elastic parts.",
    )(f)
    f = _model_options(f)
    f = click.option("--xd", "x_d", type=FiniteFloatRange(), required=True,
                     help="Advancement X_d [mm].")(f)
    f = click.option("--xb", "x_b", type=FiniteFloatRange(), required=True,
                     help="Bending length X_b [mm].")(f)
    return f


def _mechanism(params_file, sets):
    """The mechanism of ``--params`` (a bad file: exit 1) with the ``--set`` overrides (a bad
    one is a usage error, exit 2: only the command line can fix it)."""
    from coast_vision.errors import ParamsError
    from coast_vision.model import load_mechanism, parse_overrides

    if not sets:
        return load_mechanism(params_file)
    try:
        return load_mechanism(params_file, overrides=parse_overrides(sets))
    except ParamsError as exc:
        load_mechanism(params_file)  # a bad file is said as such (exit 1), before the --set
        said = str(exc)
        raise click.BadParameter(said.removeprefix("--set: "), param_hint="--set") from None


def _point_dict(kappa, x_b, x_d, params):
    from coast_vision.model import n_rot, stroke_parts

    parts = stroke_parts(kappa, x_b, x_d, params)
    return {
        "x_t_mm": parts.x_t_mm,
        "kappa_per_m": kappa,
        "x_b_mm": x_b,
        "x_d_mm": x_d,
        "friction_factor": parts.friction_factor,
        "geometric_mm": parts.geometric_mm,
        "elastic_mm": parts.elastic_mm,
        "n_rot": n_rot(x_d, params),
    }


@click.group("model")
def command() -> None:
    """The bending-joint model X_t = dL_kin(kappa, X_b) + F(X_b, X_d) E I kappa L / (dy_t E_t A_t).

    Lengths in mm, curvature in 1/m. The model is described in the module docstring of
    coast_vision.model (`python -m pydoc coast_vision.model`) and in docs/architecture.md.
    Values past the mechanism's limits are evaluated with a warning: line on stderr.
    """


@command.command("stroke")
@click.option("--kappa", "kappa", type=FiniteFloatRange(), required=True,
              help="Curvature [1/m].")
@_point_options
def stroke_cmd(kappa, x_b, x_d, params_file, sets, as_json) -> None:
    """Tendon stroke X_t [mm] that holds curvature KAPPA at X_b, X_d."""
    mech = _mechanism(params_file, sets)
    out = _point_dict(kappa, x_b, x_d, mech.params)
    _warn_past_limits(mech, {"x_t": out["x_t_mm"], "x_b": x_b, "x_d": x_d})
    if as_json:
        echo_json(out)
    else:
        click.echo(f"{out['x_t_mm']:.6g}")


@command.command("curvature")
@click.option("--xt", "x_t", type=FiniteFloatRange(), required=True,
              help="Tendon stroke X_t [mm].")
@_point_options
def curvature_cmd(x_t, x_b, x_d, params_file, sets, as_json) -> None:
    """Curvature [1/m] that tendon stroke X_t gives at X_b, X_d (slack strokes give kappa_pc)."""
    from coast_vision.model import curvature

    mech = _mechanism(params_file, sets)
    params = mech.params
    kappa = curvature(x_t, x_b, x_d, params)
    _warn_past_limits(mech, {"x_t": x_t, "x_b": x_b, "x_d": x_d})
    out = _point_dict(kappa, x_b, x_d, params)
    out["x_t_requested_mm"] = x_t
    out["slack"] = bool(kappa <= params.kappa_pc_per_m and x_t <= out["x_t_mm"] + 1e-12)
    if as_json:
        echo_json(out)
    else:
        click.echo(f"{kappa:.6g}")


_TABLE_OUT = (
    "x_t_mm",
    "x_b_mm",
    "x_d_mm",
    "kappa_per_m",
    "friction_factor",
    "geometric_mm",
    "elastic_mm",
)


def _table_rows(path: Path):
    from coast_vision.errors import DataError

    try:
        text = path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise DataError(f"{path}: no such file") from None
    rows = [
        r
        for r in csv.reader(io.StringIO(text))
        if r and any(c.strip() for c in r) and not r[0].lstrip().startswith("#")
    ]
    if not rows:
        raise DataError(
            f"{path}: empty file (expected a header with x_b_mm, x_d_mm and x_t_mm or kappa_per_m)"
        )
    header = [h.strip() for h in rows[0]]
    need = {"x_b_mm", "x_d_mm"}
    missing = sorted(need - set(header))
    if missing or not ({"x_t_mm", "kappa_per_m"} & set(header)):
        raise DataError(
            f"{path}: header {','.join(header)} needs x_b_mm, x_d_mm and x_t_mm and/or kappa_per_m"
            + (f" (missing {', '.join(missing)})" if missing else "")
        )
    return header, rows[1:]


@command.command("table")
@click.option(
    "--in",
    "in_file",
    type=click.Path(dir_okay=False),
    required=True,
    help="CSV with x_b_mm, x_d_mm and, per row, either x_t_mm or kappa_per_m.",
)
@click.option(
    "--out",
    "out_file",
    type=click.Path(dir_okay=False),
    required=True,
    callback=nonempty_name("table.csv"),
    help="CSV to write: every row completed (plus friction factor and parts).",
)
@_model_options
def table_cmd(in_file, out_file, params_file, sets) -> None:
    """Complete a grid: each row gives x_t_mm or kappa_per_m (the other left empty or absent),
    with x_b_mm and x_d_mm; the other is added, with F and the geometric and elastic parts.
    Other columns are kept. A row with both or neither, or a bad number, is an error (row listed).
    """
    import numpy as np

    from coast_vision.errors import DataError
    from coast_vision.io import check_output_paths, write_outputs
    from coast_vision.model import curvature, stroke_parts

    check_output_paths([out_file])  # before any work
    mech = _mechanism(params_file, sets)
    params = mech.params
    header, rows = _table_rows(Path(in_file))
    n = len(rows)
    col = {h: j for j, h in enumerate(header)}
    vals = {k: np.full(n, np.nan) for k in ("x_t_mm", "x_b_mm", "x_d_mm", "kappa_per_m")}
    problems = []
    for i, r in enumerate(rows):
        if len(r) != len(header):
            problems.append(f"row {i + 1}: {len(r)} fields, header has {len(header)}")
            continue
        n_before = len(problems)
        for k in vals:
            if k not in col:
                continue
            t = r[col[k]].strip()
            if t == "":
                continue
            try:
                v = float(t)
            except ValueError:
                problems.append(f"row {i + 1}: {k} {t!r} is not a number")
                continue
            if not math.isfinite(v):
                problems.append(f"row {i + 1}: {k} {t!r} is not finite")
                continue
            vals[k][i] = v
        if len(problems) > n_before:
            continue
        if np.isnan(vals["x_b_mm"][i]) or np.isnan(vals["x_d_mm"][i]):
            problems.append(f"row {i + 1}: x_b_mm and x_d_mm are both needed")
        has_t, has_k = not np.isnan(vals["x_t_mm"][i]), not np.isnan(vals["kappa_per_m"][i])
        if has_t == has_k:
            problems.append(f"row {i + 1}: give exactly one of x_t_mm and kappa_per_m")
    if problems:
        shown = "\n  ".join(problems[:20])
        more = f"\n  ... and {len(problems) - 20} more" if len(problems) > 20 else ""
        raise DataError(f"{in_file}: {len(problems)} bad row(s):\n  {shown}{more}")
    by_t = ~np.isnan(vals["x_t_mm"])
    kappa = vals["kappa_per_m"].copy()
    if np.any(by_t):
        kappa[by_t] = curvature(
            vals["x_t_mm"][by_t], vals["x_b_mm"][by_t], vals["x_d_mm"][by_t], params
        )
    parts = stroke_parts(kappa, vals["x_b_mm"], vals["x_d_mm"], params)
    x_t = np.where(by_t, vals["x_t_mm"], parts.x_t_mm)  # slack rows keep the stroke given
    extra = [h for h in header if h not in _TABLE_OUT]
    out_cols = list(_TABLE_OUT) + extra
    computed = {
        "x_t_mm": x_t,
        "x_b_mm": vals["x_b_mm"],
        "x_d_mm": vals["x_d_mm"],
        "kappa_per_m": kappa,
        "friction_factor": parts.friction_factor,
        "geometric_mm": parts.geometric_mm,
        "elastic_mm": parts.elastic_mm,
    }
    _warn_past_limits(mech, {"x_t": x_t, "x_b": vals["x_b_mm"], "x_d": vals["x_d_mm"]},
                      rows=True)
    buf = io.StringIO(newline="")
    w = csv.writer(buf)
    w.writerow(out_cols)
    for i, r in enumerate(rows):
        w.writerow([f"{computed[c][i]:.10g}" for c in _TABLE_OUT] + [r[col[h]] for h in extra])
    write_outputs([(out_file, buf.getvalue().encode("utf-8"))])
    progress(
        f"wrote {n} rows to {out_file} ({int(by_t.sum())} from x_t_mm, "
        f"{int((~by_t).sum())} from kappa_per_m)"
    )


@command.command("plot")
@click.option(
    "--xb",
    "x_b",
    default="30,40,50,60",
    show_default=True,
    help="Bending lengths X_b [mm], comma-separated (one curve each).",
)
@click.option(
    "--xd",
    "x_d",
    default="200,250",
    show_default=True,
    help="Advancements X_d [mm], comma-separated (one panel each).",
)
@click.option(
    "--out",
    "out_file",
    type=click.Path(dir_okay=False),
    required=True,
    callback=figure_path("fig5.png"),
    help="Figure to write (.png, .svg or .pdf).",
)
@click.option(
    "--data",
    "data_file",
    type=click.Path(dir_okay=False),
    default=None,
    help="Measurement CSV to overlay.",
)
@click.option(
    "--kappa-end",
    "kappa_end",
    type=FiniteFloatRange(min=0.0, min_open=True),
    default=30.0,
    show_default=True,
    help="Curves run to the stroke giving this [1/m].",
)
@_model_options
def plot_cmd(x_b, x_d, out_file, data_file, kappa_end, params_file, sets) -> None:
    """Curvature against tendon stroke for each X_b at each X_d (the seed's Fig. 5).

    With --data the measurements are drawn over the curves: without --xb / --xd at every
    X_b and X_d they hold (a curve and a panel each); with them, only the points at the
    values given (the others are counted on stderr).
    """
    from coast_vision.io import check_output_paths
    from coast_vision.measurements import load_measurements
    from coast_vision.plots import model as plots

    xbs = parse_floats(x_b, name="--xb")
    xds = parse_floats(x_d, name="--xd")
    if not xbs or not xds:
        raise click.BadParameter("give at least one value", param_hint="--xb/--xd")
    check_output_paths([out_file])  # before any work
    mech = _mechanism(params_file, sets)
    _warn_past_limits(mech, {"x_b": xbs, "x_d": xds})
    data = load_measurements(data_file, limits=mech) if data_file else None
    import numpy as np

    ctx = click.get_current_context()
    given = [ctx.get_parameter_source(k) == click.core.ParameterSource.COMMANDLINE
             for k in ("x_b", "x_d")]
    if data is not None and any(given):
        # the grid asked for: the data's other X_b / X_d would add curves and panels to it
        keep = np.ones(data.n, bool)
        for on, col, vals in zip(given, (data.x_b_mm, data.x_d_mm), (xbs, xds), strict=True):
            if on:
                keep &= np.isclose(np.asarray(col)[:, None], np.asarray(vals)[None, :],
                                   rtol=0, atol=1e-6).any(axis=1)
        if not keep.any():
            raise click.BadParameter(
                f"none of the {data.n} measurements in {data_file} lies at the --xb / --xd "
                "given; leave them out to draw the data's own", param_hint="--xb/--xd")
        if not keep.all():
            progress(f"{int((~keep).sum())} of {data.n} measurements lie off the --xb / --xd "
                     "given and are not drawn (leave those options out to draw all)")
        data = data.subset(np.flatnonzero(keep))
    # one file, written atomically (all or nothing) by plot_curves
    _write_or_say(lambda: plots.plot_curves(mech.params, x_b_mm=xbs, x_d_mm=xds, out=out_file,
                                            data=data, kappa_end_per_m=kappa_end), out_file)
    progress(f"wrote {out_file}")


def _fit_text(fit) -> str:
    lines = [
        f"fit of {', '.join(fit.free)} on {fit.n_points} points (dof {fit.dof}): "
        f"{'converged' if fit.success else 'NOT converged'}"
    ]
    lines.append(f"{'key':>12s} {'initial':>12s} {'estimate':>12s} {'std error':>11s}")
    for k in fit.free:
        init = fit.to_dict()["initial"][k]
        lines.append(f"{k:>12s} {init:12.6g} {fit.estimates[k]:12.6g} {fit.std_errors[k]:11.3g}")
    if len(fit.free) > 1:
        lines.append("correlation:")
        for i, k in enumerate(fit.free):
            lines.append(f"{k:>12s} " + " ".join(f"{v:+6.3f}" for v in fit.correlation[i]))
    lines.append(f"RMSE [1/m]: initial {fit.rmse_initial_per_m:.4g}, fitted {fit.rmse_per_m:.4g}")
    lines.append(f"{'X_d [mm]':>9s} {'X_b [mm]':>9s} {'n':>4s} {'initial':>9s} {'fitted':>9s}")
    for g in fit.groups:
        lines.append(
            f"{g.x_d_mm:9g} {g.x_b_mm:9g} {g.n:4d} {g.rmse_initial_per_m:9.4g} "
            f"{g.rmse_fitted_per_m:9.4g}"
        )
    if fit.rmse_by_direction:
        lines.append(
            "RMSE by direction [1/m]: "
            + ", ".join(f"{k} {v:.4g}" for k, v in fit.rmse_by_direction.items())
        )
    for w in fit.warnings:
        lines.append(f"warning: {w}")
    return "\n".join(lines)


@command.command("fit")
@click.argument("data_file", type=click.Path(dir_okay=False))
@click.option(
    "--free",
    "free",
    default="eta,mu_inn,mu_poly",
    show_default=True,
    help="Comma-separated parameter keys to fit (any numeric model keys).",
)
@_model_options
@click.option(
    "--out",
    "out_file",
    type=click.Path(dir_okay=False),
    required=True,
    callback=nonempty_name("fitted.toml"),
    help="Fitted parameters TOML to write (top-level keys; use with --params).",
)
@click.option(
    "--report",
    "report_dir",
    type=click.Path(file_okay=False),
    default=None,
    callback=nonempty_name("report"),
    help="Folder for the report: fit.png (data vs model), group_rmse.csv, fit.json. The TOML "
    "and the report are written all or none.",
)
@click.option("--json", "as_json", is_flag=True, help="Print the fit as JSON.")
def fit_cmd(data_file, free, params_file, sets, out_file, report_dir, as_json) -> None:
    """Fit model parameters to measured curvature (nonlinear least squares on curvature).

    DATA_FILE is a measurement CSV (x_t_mm, x_b_mm, x_d_mm, kappa_per_m [, direction, trial,
    kappa_std_per_m]). Reports estimates with standard errors, their correlation (a warning when
    |corr| > 0.95), and the RMSE overall and per (X_d, X_b) group, as the seed's Table II.
    """
    from coast_vision import model
    from coast_vision.io import check_output_paths, render_to_bytes, write_outputs
    from coast_vision.measurements import load_measurements

    report_names = {"json": "fit.json", "groups_csv": "group_rmse.csv", "figure": "fit.png"}
    targets = [Path(out_file)]
    if report_dir:
        targets += [Path(report_dir) / n for n in report_names.values()]
    check_output_paths(targets)  # before any work
    mech = _mechanism(params_file, sets)
    data = load_measurements(data_file, limits=mech)
    free_keys = tuple(k.strip() for k in free.split(",") if k.strip())
    if not free_keys:
        raise click.BadParameter("name at least one key", param_hint="--free")
    progress(f"fitting {', '.join(free_keys)} to {data.n} points from {data_file}")
    fit = model.fit_params(data, free=free_keys, params=mech.params)
    comment = (
        f"fitted by `coast model fit` on {data_file} ({fit.n_points} points), free: "
        f"{', '.join(fit.free)}; RMSE {fit.rmse_per_m:.4g} 1/m (initial "
        f"{fit.rmse_initial_per_m:.4g})\n"
        + "\n".join(f"{k} = {fit.estimates[k]:.6g} +- {fit.std_errors[k]:.3g}" for k in fit.free)
        # (so that whoever loads the file later sees them too)
        + "".join(f"\nwarning: {w}" for w in fit.warnings)
    )
    # model.py's writers write files: they render into a scratch folder, then all the files
    # are written together (or, on an error, none left, nor the report folder)
    made: dict[str, Path] = {}  # the report's files, by write_fit_report's keys

    def draw(d: Path) -> None:
        model.write_params_toml(d / "params.toml", fit.params, comment=comment)
        if report_dir:
            made.update(model.write_fit_report(d / "report", fit, data))

    rendered: dict[str, bytes] = {}
    _write_or_say(lambda: rendered.update(render_to_bytes(draw)),
                  f"{out_file} (rendering in the temporary folder {tempfile.gettempdir()}; "
                  "nothing was written)")
    write_outputs([(targets[0], rendered["params.toml"])]
                  + [(Path(report_dir) / n, rendered[f"report/{made[k].name}"])
                     for k, n in report_names.items() if report_dir])
    paths = {k: Path(report_dir) / n for k, n in report_names.items()} if report_dir else None
    if as_json:
        for w in fit.warnings:
            progress(f"warning: {w}")
        d = fit.to_dict()
        d["out"] = str(out_file)
        d["report"] = {k: str(v) for k, v in paths.items()} if paths else None
        echo_json(d)
    else:
        click.echo(_fit_text(fit))
    progress(f"wrote {out_file}" + (f" and the report in {report_dir}" if report_dir else ""))
