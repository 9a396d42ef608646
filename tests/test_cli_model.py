"""Tests of ``coast model`` (stroke, curvature, table, plot, fit) through click's CliRunner."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
from click.testing import CliRunner

from coast_vision.cli.main import cli
from coast_vision.measurements import Measurements, write_measurements
from coast_vision.model import ModelParams, curvature, load_params, sweep_design, tendon_stroke

P = ModelParams()


def run(*args):
    return CliRunner().invoke(cli, ["model", *map(str, args)])


def test_stroke_and_curvature_worked_example():
    r = run("stroke", "--kappa", 10, "--xb", 40, "--xd", 330)
    assert r.exit_code == 0, r.output
    assert float(r.output) == pytest.approx(0.491, abs=5e-4)
    r = run("stroke", "--kappa", 10, "--xb", 40, "--xd", 330, "--json")
    d = json.loads(r.output)
    assert d["friction_factor"] == pytest.approx(4.965, abs=1e-3)
    assert d["geometric_mm"] == pytest.approx(0.1334, abs=5e-5)
    assert d["x_t_mm"] == pytest.approx(d["geometric_mm"] + d["elastic_mm"])
    r = run("curvature", "--xt", d["x_t_mm"], "--xb", 40, "--xd", 330, "--json")
    c = json.loads(r.output)
    assert c["kappa_per_m"] == pytest.approx(10.0, abs=1e-6) and c["slack"] is False
    assert c["friction_factor"] == pytest.approx(d["friction_factor"])
    r = runs("curvature", "--xt", -0.1, "--xb", 40, "--xd", 330, "--json")
    assert json.loads(r.stdout)["slack"] is True and "is below" in r.stderr


def test_set_and_params_file(tmp_path):
    r = run(
        "stroke",
        "--kappa",
        10,
        "--xb",
        40,
        "--xd",
        330,
        "--set",
        "eta=1",
        "--set",
        "mu_inn=0",
        "--set",
        "mu_poly=0",
    )
    assert float(r.output) == pytest.approx(0.205, abs=5e-4)
    f = tmp_path / "p.toml"
    f.write_text("eta = 1.0\nmu_inn = 0.0\nmu_poly = 0.0\n")
    r = run("stroke", "--kappa", 10, "--xb", 40, "--xd", 330, "--params", f)
    assert float(r.output) == pytest.approx(0.205, abs=5e-4)


def test_errors_exit_one_with_a_message_and_bad_options_exit_two():
    # a bad --set is the command line's: a usage error (exit 2), as a bad option value is
    r = run("stroke", "--kappa", 10, "--xb", 40, "--xd", 330, "--set", "etaa=1")
    assert r.exit_code == 2 and "unknown model parameter(s) in --set: etaa" in r.output
    assert "Traceback" not in r.output
    r = run("stroke", "--kappa", 10, "--xb", 90, "--xd", 330)
    assert r.exit_code == 1 and "x_b_mm = 90" in r.output
    r = run("stroke", "--kappa", 10, "--xb", 40, "--xd", 330, "--set", "eta=0.5")
    assert r.exit_code == 2 and "eta = 0.5" in r.output
    r = run("stroke", "--kappa", 10, "--xb", 40, "--xd", 330, "--set", "mu_inn=abc")
    assert r.exit_code == 2 and "mu_inn must be a number, got 'abc'" in r.output
    assert "--set: --set" not in r.output
    r = run("stroke", "--kappa", "ten", "--xb", 40, "--xd", 330)
    assert r.exit_code == 2
    r = run("curvature", "--xb", 40, "--xd", 330)
    assert r.exit_code == 2


def test_table_completes_each_row(tmp_path):
    grid = tmp_path / "grid.csv"
    grid.write_text("x_t_mm,x_b_mm,x_d_mm,kappa_per_m,note\n0.5,40,200,,a\n,30,250,12,b\n")
    out = tmp_path / "out.csv"
    r = run("table", "--in", grid, "--out", out)
    assert r.exit_code == 0, r.output
    rows = list(csv.DictReader(out.open()))
    assert [row["note"] for row in rows] == ["a", "b"]
    assert float(rows[0]["kappa_per_m"]) == pytest.approx(curvature(0.5, 40, 200, P), rel=1e-8)
    assert float(rows[1]["x_t_mm"]) == pytest.approx(tendon_stroke(12, 30, 250, P), rel=1e-8)
    assert float(rows[1]["friction_factor"]) > 1
    bad = tmp_path / "bad.csv"
    bad.write_text("x_t_mm,x_b_mm,x_d_mm,kappa_per_m\n0.5,40,200,3\nabc,40,200,\n")
    r = run("table", "--in", bad, "--out", tmp_path / "o2.csv")
    assert r.exit_code == 1
    assert "row 1: give exactly one of x_t_mm and kappa_per_m" in r.output
    assert "row 2: x_t_mm 'abc' is not a number" in r.output
    assert not (tmp_path / "o2.csv").exists()


def _data(tmp_path, truth, seed=0):
    xt, xb, xd, k = sweep_design(truth)
    rng = np.random.default_rng(seed)
    f = tmp_path / "meas.csv"
    write_measurements(f, Measurements.from_arrays(xt, xb, xd, k + rng.normal(0, 0.2, k.size)))
    return f


def test_plot_writes_a_figure(tmp_path):
    out = tmp_path / "fig5.png"
    r = run(
        "plot", "--xb", "30,40,50,60", "--xd", "200,250", "--out", out, "--data", _data(tmp_path, P)
    )
    assert r.exit_code == 0, r.output
    assert out.stat().st_size > 20000
    r = run("plot", "--xb", "30,x", "--out", out)
    assert r.exit_code == 2


def test_params_files_that_cannot_be_used_exit_1_with_the_reason(tmp_path):
    """--params with a misspelt table or a file that is not UTF-8 text: exit 1 and a message
    naming the file and what to do, no traceback (the table was left unread, the decoding
    error a traceback)."""
    f = tmp_path / "p.toml"
    f.write_text("[model]\neta = 1.0\n[limit.x_t]\nmax_mm = 0.5\n")
    r = run("stroke", "--kappa", 10, "--xb", 40, "--xd", 330, "--params", f)
    assert r.exit_code == 1 and isinstance(r.exception, SystemExit)
    assert "p.toml: unknown table [limit] (did you mean 'limits'?)" in r.output
    f.write_bytes("# réglé\neta = 1.0\n".encode("latin-1"))
    r = run("stroke", "--kappa", 10, "--xb", 40, "--xd", 330, "--params", f)
    assert r.exit_code == 1 and isinstance(r.exception, SystemExit)
    assert "p.toml: not UTF-8 text (is it a TOML file?)" in r.output


def test_fit_writes_params_and_report(tmp_path):
    truth = P.replace(eta=1.008, mu_inn=0.30, mu_poly=0.62)
    data = _data(tmp_path, truth, seed=3)
    out = tmp_path / "fitted.toml"
    rep = tmp_path / "report"
    r = run("fit", data, "--out", out, "--report", rep, "--json")
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    for k in ("eta", "mu_inn", "mu_poly"):
        assert abs(d["estimates"][k] - getattr(truth, k)) < 4 * d["std_errors"][k]
    assert len(d["groups"]) == 8
    fitted = load_params(out)
    assert fitted.mu_inn == pytest.approx(d["estimates"]["mu_inn"], rel=1e-6)
    r = run("stroke", "--kappa", 10, "--xb", 40, "--xd", 330, "--params", out)  # loads back
    assert r.exit_code == 0 and float(r.output) == pytest.approx(
        tendon_stroke(10.0, 40.0, 330.0, fitted), abs=5e-4)
    assert {p.name for p in rep.iterdir()} == {"fit.png", "group_rmse.csv", "fit.json"}
    r = run("fit", data, "--free", "mu_inn", "--out", tmp_path / "f2.toml")
    assert r.exit_code == 0 and "RMSE [1/m]" in r.output and "mu_inn" in r.output
    r = run("fit", data, "--free", "eta,foo", "--out", tmp_path / "f3.toml")
    assert r.exit_code == 1 and "foo" in r.output


def test_fit_refuses_an_out_that_is_one_of_the_report_s_files(tmp_path):
    """--out r/fit.json with --report r: refused before any work, nothing written (the
    report's fit.json replaced the parameters, and the command said it wrote them)."""
    data = _data(tmp_path, P, seed=4)
    rep = tmp_path / "r"
    r = run("fit", data, "--free", "mu_inn", "--out", rep / "fit.json", "--report", rep)
    assert r.exit_code == 1
    assert "two of this command's outputs are that file" in r.output
    assert not rep.exists()


def test_fit_rejects_bad_data(tmp_path):
    f = tmp_path / "bad.csv"
    f.write_text("x_t_mm,x_b_mm,x_d,kappa_per_m\n0.1,30,200,1\n")
    r = run("fit", f, "--out", tmp_path / "o.toml")
    assert r.exit_code == 1 and "did you mean x_d_mm" in r.output


def runs(*args):
    """Invoke with stdout and stderr apart."""
    return CliRunner().invoke(cli, ["model", *map(str, args)], catch_exceptions=False)


@pytest.mark.parametrize("args", [
    ("curvature", "--xt", "nan", "--xb", 40, "--xd", 200),
    ("curvature", "--xt", 0.5, "--xb", "nan", "--xd", 200),
    ("curvature", "--xt", 0.5, "--xb", 40, "--xd", "inf"),
    ("stroke", "--kappa", "nan", "--xb", 40, "--xd", 200),
    ("stroke", "--kappa", "-inf", "--xb", 40, "--xd", 200),
])
def test_point_commands_refuse_non_finite_values_as_usage_errors(args):
    """--xt nan printed nan with exit 0."""
    r = runs(*args)
    assert r.exit_code == 2, r.output
    assert "is not a finite number" in r.stderr and r.stdout == ""


def test_point_commands_warn_past_the_mechanism_limits_and_print_the_bare_number():
    """Model evaluations past the mechanism's limits (x_t 5 mm, x_d 1500 mm) are made, with a
    warning: line on stderr (they were silent); stdout stays the number alone."""
    r = runs("curvature", "--xt", 100, "--xb", 40, "--xd", 200)
    assert r.exit_code == 0, r.output
    assert float(r.stdout) == pytest.approx(curvature(100, 40, 200, P), rel=1e-5)
    assert r.stderr == ("warning: x_t = 100 mm is above the mechanism's x_t max 5 mm "
                        "([limits.x_t] max_mm); the model is evaluated there all the same\n")
    r = runs("stroke", "--kappa", 10, "--xb", 40, "--xd", 1e6)
    assert r.exit_code == 0, r.output
    assert float(r.stdout) == pytest.approx(tendon_stroke(10, 40, 1e6, P), rel=1e-5)
    assert r.stderr.splitlines() == ["warning: x_d = 1e+06 mm is above the mechanism's x_d max "
                                     "1500 mm ([limits.x_d] max_mm); the model is evaluated "
                                     "there all the same"]
    r = runs("stroke", "--kappa", 30, "--xb", 75, "--xd", 0, "--json")  # the stroke itself: 7.19
    assert json.loads(r.stdout)["x_t_mm"] == pytest.approx(7.186, abs=1e-3)
    assert r.stderr.startswith("warning: x_t = 7.18589 mm is above the mechanism's x_t max 5 mm")
    r = runs("stroke", "--kappa", 10, "--xb", 40, "--xd", 330, "--set", "limits.x_d.max_mm=300")
    assert "x_d = 330 mm is above the mechanism's x_d max 300 mm" in r.stderr
    for args in (("--xt", 0.3, "--xb", 40, "--xd", 1500), ("--xt", 0, "--xb", 40, "--xd", 0)):
        r = runs("curvature", *args)  # at the limits: no warning
        assert r.exit_code == 0 and r.stderr == "", r.output
    # a stroke below the axis's min (a slack tendon) is said too, as one above its max: it
    # printed the pre-curvature and nothing else
    r = runs("curvature", "--xt", -0.1, "--xb", 40, "--xd", 0)
    assert r.exit_code == 0 and "x_t = -0.1 mm is below the mechanism's x_t min" in r.stderr
    # below the range, the model refuses as before
    r = runs("curvature", "--xt", 0.3, "--xb", 40, "--xd", -1)
    assert r.exit_code == 1 and "x_d_mm = -1 is negative" in r.stderr
    r = runs("curvature", "--xt", 0.3, "--xb", 76, "--xd", 10)
    assert r.exit_code == 1 and "x_b_mm = 76 is outside [0, 75]" in r.stderr


def test_table_warns_of_rows_past_the_mechanism_limits(tmp_path):
    grid = tmp_path / "grid.csv"
    grid.write_text("x_t_mm,x_b_mm,x_d_mm,kappa_per_m\n0.5,40,200,\n100,40,200,\n,75,0,30\n"
                    "0.5,40,2000,\n")
    out = tmp_path / "out.csv"
    r = runs("table", "--in", grid, "--out", out)
    assert r.exit_code == 0, r.output
    assert r.stderr.splitlines()[:2] == [
        "warning: x_t_mm above the mechanism's x_t max 5 mm ([limits.x_t] max_mm) in 2 rows "
        "(first row 2: 100 mm); the model is evaluated there all the same",
        "warning: x_d_mm above the mechanism's x_d max 1500 mm ([limits.x_d] max_mm) in 1 row "
        "(first row 4: 2000 mm); the model is evaluated there all the same"]
    rows = list(csv.DictReader(out.open()))
    assert float(rows[1]["kappa_per_m"]) == pytest.approx(curvature(100, 40, 200, P), rel=1e-8)


@pytest.fixture(scope="module")
def meas_csv(tmp_path_factory):
    """A seeded measurement CSV (the simulated rig, seed 7)."""
    from coast_vision.sim.plant import simulate

    f = tmp_path_factory.mktemp("meas") / "data.csv"
    write_measurements(f, simulate(None, base="seed-eq4", noise_per_m=0.3, seed=7).measurements)
    return f


def _no_work(monkeypatch):
    """Fitting, reading a table and drawing fail the test: output checks come first."""
    def boom(*a, **k):
        raise AssertionError("work was done before the outputs were checked")

    for name in ("coast_vision.model.fit_params", "coast_vision.plots.model.plot_curves",
                 "coast_vision.model.curvature"):
        monkeypatch.setattr(name, boom)


def _files(d):
    return sorted(str(p.relative_to(d)) for p in d.rglob("*"))


@pytest.mark.parametrize("cmd", [
    ("fit", "{data}", "--out", "{d}/afile/x.toml"),
    ("fit", "{data}", "--out", "{d}/ok/p.toml", "--report", "{d}/afile/rep"),
    ("table", "--in", "{grid}", "--out", "{d}/afile/x.csv"),
    ("plot", "--out", "{d}/afile/a.png"),
])
def test_outputs_that_cannot_be_written_exit_1_before_any_work(tmp_path, monkeypatch, meas_csv,
                                                               cmd):
    """Were OSError / PermissionError tracebacks after the work; fit --report into a file's
    folder also left --out's TOML written."""
    (tmp_path / "afile").write_text("mine")
    grid = tmp_path / "grid.csv"
    grid.write_text("x_t_mm,x_b_mm,x_d_mm\n0.5,40,200\n")
    before = _files(tmp_path)
    _no_work(monkeypatch)
    r = runs(*(a.format(d=tmp_path, data=meas_csv, grid=grid) for a in cmd))
    assert r.exit_code == 1, r.output
    assert r.stderr.startswith("error: cannot write ") and "afile is a file, not a folder" \
        in r.stderr and "Traceback" not in r.output
    assert _files(tmp_path) == before


@pytest.mark.parametrize("fail_at", ["/rep/fit.png", "fit.png"])
def test_fit_writes_all_its_files_or_none(tmp_path, meas_csv, disk_full_at, fail_at):
    """The disk fails at the report's figure (the last file), or while the files are made in
    the scratch folder: neither the params TOML nor the report's other files are left."""
    disk_full_at(fail_at)
    r = runs("fit", meas_csv, "--out", tmp_path / "p.toml", "--report", tmp_path / "rep")
    assert r.exit_code == 1, r.output
    assert "No space left on device" in r.stderr and "Traceback" not in r.output
    if fail_at.startswith("/"):
        assert "none of p.toml, fit.json, group_rmse.csv, fit.png was written" in r.stderr
    else:
        assert "temporary folder" in r.stderr and "nothing was written" in r.stderr
    assert _files(tmp_path) == []


def test_table_and_plot_write_failures_are_errors_not_tracebacks(tmp_path, disk_full_at):
    grid = tmp_path / "grid.csv"
    grid.write_text("x_t_mm,x_b_mm,x_d_mm\n0.5,40,200\n")
    disk_full_at(".csv")
    r = runs("table", "--in", grid, "--out", tmp_path / "o.csv")
    assert r.exit_code == 1 and "No space left on device" in r.stderr, r.output
    disk_full_at(".png")
    r = runs("plot", "--out", tmp_path / "a.png")
    assert r.exit_code == 1 and "No space left on device" in r.stderr, r.output
    assert _files(tmp_path) == ["grid.csv"]


@pytest.mark.parametrize("cmd, opt", [
    (("plot", "--out", "a.xyz"), "--out"),
    (("plot", "--out", "a"), "--out"),
    (("plot", "--out", ""), "--out"),
    (("table", "--in", "grid.csv", "--out", ""), "--out"),
    (("fit", "data.csv", "--out", ""), "--out"),
    (("fit", "data.csv", "--out", "p.toml", "--report", " "), "--report"),
])
def test_bad_output_names_are_usage_errors_before_any_work(tmp_path, monkeypatch, cmd, opt):
    """plot --out a.xyz was a ValueError after drawing (format not supported), --out "" a
    traceback."""
    monkeypatch.chdir(tmp_path)
    _no_work(monkeypatch)
    r = runs(*cmd)
    assert r.exit_code == 2, r.output
    assert opt in r.stderr and ("an empty file name" in r.stderr or ".png, .svg or .pdf"
                                in r.stderr)
    assert _files(tmp_path) == []


def test_plot_accepts_svg_and_pdf(tmp_path):
    for name in ("a.svg", "a.PDF"):
        r = runs("plot", "--xb", 40, "--xd", 200, "--out", tmp_path / name)
        assert r.exit_code == 0, r.output
    assert (tmp_path / "a.svg").read_text().lstrip().startswith("<?xml")
    assert (tmp_path / "a.PDF").read_bytes().startswith(b"%PDF")


def test_model_help_points_to_what_is_in_the_repository():
    r = runs("--help")
    assert r.exit_code == 0
    text = " ".join(r.stdout.split())
    assert "shared/design" not in text
    assert "python -m pydoc coast_vision.model" in text and "docs/architecture.md" in text
    from pathlib import Path

    assert (Path(__file__).parents[1] / "docs" / "architecture.md").is_file()


def test_plot_with_data_keeps_to_the_xb_and_xd_given(tmp_path):
    """--data with --xb / --xd: only the measurements at those values are drawn (the data's
    other X_b and X_d added curves and panels the user had not asked for), the rest counted;
    none there is a usage error; without them the data's grid is drawn."""
    from coast_vision.measurements import load_measurements
    from coast_vision.sample_images import sample_path

    csv_file = sample_path("bending", "seed_eq4.csv")
    m = load_measurements(csv_file)
    on = np.isin(np.round(m.x_b_mm, 6), [30.0, 60.0]) & np.isclose(m.x_d_mm, 200.0)
    assert 0 < on.sum() < m.n
    r = runs("plot", "--data", csv_file, "--xb", "30,60", "--xd", 200, "--out", tmp_path / "a.png")
    assert r.exit_code == 0, r.output
    assert f"{m.n - int(on.sum())} of {m.n} measurements lie off the --xb / --xd" in r.stderr
    r = runs("plot", "--data", csv_file, "--xd", 999, "--out", tmp_path / "b.png")
    assert r.exit_code == 2 and "none of the" in r.stderr and not (tmp_path / "b.png").exists()
    r = runs("plot", "--data", csv_file, "--out", tmp_path / "c.png")
    assert r.exit_code == 0 and "lie off" not in r.stderr


def test_a_stroke_below_the_mechanism_s_min_is_said():
    """curvature --xt -1: the model's answer (the pre-curvature: the tendon is slack) with a
    warning, as for a value above the max (it printed 0 and said nothing)."""
    r = runs("curvature", "--xt", -1, "--xb", 40, "--xd", 200)
    assert r.exit_code == 0 and float(r.stdout) == pytest.approx(P.kappa_pc_per_m, abs=1e-9)
    assert "x_t = -1 mm is below the mechanism's x_t min 0 mm: the tendon is slack" in r.stderr
    r = runs("curvature", "--xt", 0.5, "--xb", 40, "--xd", 200)
    assert r.exit_code == 0 and "warning" not in r.stderr


def test_help_says_finite_where_click_said_none():
    r = runs("stroke", "--help")
    assert r.exit_code == 0 and "x<=None" not in r.stdout and "[finite; required]" in r.stdout
