"""``coast discrepancy``: JSON keys, report folder, frames + command log, exit codes."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

from coast_vision.cli.main import cli
from coast_vision.io import write_image_atomic
from coast_vision.measurements import write_measurements
from coast_vision.sim.plant import PlantDesign, simulate


@pytest.fixture(scope="module")
def slack_csv(tmp_path_factory):
    pd = simulate({"tendon_slack": {"slack_mm": 0.06}}, noise_per_m=0.3, seed=2)
    path = tmp_path_factory.mktemp("disc") / "data.csv"
    write_measurements(path, pd.measurements)
    return path


def test_json_output(slack_csv):
    res = CliRunner().invoke(
        cli,
        [
            "discrepancy",
            str(slack_csv),
            "--json",
            "--candidates",
            "tendon_slack,hysteresis,precurvature",
        ],
    )
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    for key in (
        "effects_added",
        "rmse_before_per_m",
        "rmse_after_per_m",
        "noise_per_m",
        "noise_source",
        "steps",
        "where",
        "confounded",
    ):
        assert key in out
    assert out["effects_added"] == ["tendon_slack"]
    assert out["noise_source"] == "scatter within sweeps"
    assert out["steps"][0]["effect"] == "tendon_slack"
    assert {"rmse_per_m", "score", "params"} <= set(out["steps"][0])
    assert out["rmse_after_per_m"] < out["rmse_before_per_m"]


def test_text_and_report_folder(slack_csv, tmp_path):
    rep = tmp_path / "rep"
    res = CliRunner().invoke(
        cli,
        [
            "discrepancy",
            str(slack_csv),
            "--noise-per-m",
            "0.3",
            "--report",
            str(rep),
            "--candidates",
            "tendon_slack,low_stroke_compliance",
        ],
    )
    assert res.exit_code == 0, res.output
    assert "tendon_slack" in res.stdout and "RMSE per (X_d, X_b) group" in res.stdout
    for name in ("report.json", "report.md", "groups.csv", "residuals.png", "model_vs_data.png"):
        assert (rep / name).stat().st_size > 0


def test_usage_and_user_errors(slack_csv, tmp_path):
    r = CliRunner()
    res = r.invoke(cli, ["discrepancy"])
    assert res.exit_code == 2 and "DATA.csv" in res.output
    res = r.invoke(cli, ["discrepancy", "--frames", str(tmp_path)])
    assert res.exit_code == 2 and "--log" in res.output
    res = r.invoke(cli, ["discrepancy", str(slack_csv), "--noise-per-m", "-1"])
    assert res.exit_code == 2
    res = r.invoke(cli, ["discrepancy", str(slack_csv), "--base", "seed-eq9"])
    assert res.exit_code == 1 and "error:" in res.output and "seed-eq1" in res.output
    assert "Traceback" not in res.output
    res = r.invoke(cli, ["discrepancy", str(tmp_path / "missing.csv")])
    assert res.exit_code == 1 and "no such" in res.output
    res = r.invoke(cli, ["discrepancy", str(slack_csv), "--candidates", "magic"])
    assert res.exit_code == 1 and "known effects" in res.output


def test_frames_and_command_log(tmp_path):
    """Camera frames of a plant with hidden spool friction, through the CLI; a frame file that
    cannot be read is said and left out, as a frame without a wire is."""
    from coast_vision.sim.camera import render

    des = PlantDesign(
        x_b_mm=(30.0, 50.0),
        x_d_mm=(200.0, 250.0),
        n_steps=5,
        directions=("up",),
        kappa_max_per_m=25.0,
    )
    pd = simulate({"spool_friction": {"mu_spool": 0.35}}, design=des, noise_per_m=0.0, seed=0)
    m = pd.measurements
    folder = tmp_path / "frames"
    for i, (k, xb) in enumerate(zip(pd.kappa_true_per_m, m.x_b_mm, strict=True)):
        img, _ = render(
            kappa_per_m=float(k), x_b_mm=float(xb), mm_per_px=0.05, seed=i, width=640, height=480
        )
        write_image_atomic(folder / f"frame_{i:03d}.png", img)
    cut = folder / "frame_003.png"
    cut.write_bytes(cut.read_bytes()[:5000])
    lines = ["frame,x_t_mm,x_b_mm,x_d_mm"]
    lines += [
        f"{i},{a!r},{b!r},{c!r}"
        for i, (a, b, c) in enumerate(
            zip(m.x_t_mm.tolist(), m.x_b_mm.tolist(), m.x_d_mm.tolist(), strict=True)
        )
    ]
    log = tmp_path / "commands.csv"
    log.write_text("\n".join(lines) + "\n")
    res = CliRunner().invoke(
        cli,
        [
            "discrepancy",
            "--frames",
            str(folder),
            "--log",
            str(log),
            "--mm-per-px",
            "0.05",
            "--json",
            "--candidates",
            "spool_friction,tendon_slack,notch_friction",
        ],
    )
    assert res.exit_code == 0, res.output
    assert "frame 3: cannot be read, skipped: " in res.stderr and "truncated PNG" in res.stderr
    assert f"{m.n - 1} frames measured" in res.stderr
    out = json.loads(res.stdout)
    assert out["effects_added"][:1] == ["spool_friction"]
    assert out["noise_source"] == "kappa_std_per_m column"
    mu = out["steps"][0]["params"]["spool_friction.mu_spool"]["value"]
    assert mu == pytest.approx(0.35, abs=0.04)
    assert np.isfinite(out["rmse_after_per_m"])


@pytest.fixture(scope="module")
def eq4_csv(tmp_path_factory):
    path = tmp_path_factory.mktemp("disc_eq4") / "data.csv"
    write_measurements(path, simulate(None, base="seed-eq4", noise_per_m=0.3, seed=7).measurements)
    return path


def test_a_report_folder_that_cannot_be_written_is_refused_before_any_work(
    eq4_csv, tmp_path, monkeypatch
):
    monkeypatch.chdir(tmp_path)
    afile = tmp_path / "afile"  # a parent that is a file (as root, a read-only folder is not)
    afile.write_text("")
    r = CliRunner()
    res = r.invoke(cli, ["discrepancy", str(eq4_csv), "--report", str(afile / "r")])
    assert res.exit_code == 1 and "afile is a file" in res.stderr, res.output
    assert "diagnosing" not in res.stderr and "Traceback" not in res.output
    res = r.invoke(cli, ["discrepancy", str(eq4_csv), "--report", str(afile)])
    assert res.exit_code == 2
    (tmp_path / "inway" / "report.md").mkdir(parents=True)
    res = r.invoke(cli, ["discrepancy", str(eq4_csv), "--report", str(tmp_path / "inway")])
    assert res.exit_code == 1 and "report.md: a folder of that name is in the way" in res.stderr
    assert "diagnosing" not in res.stderr
    res = r.invoke(cli, ["discrepancy", str(eq4_csv), "--report", ""])  # wrote into "."
    assert res.exit_code == 2 and "empty folder name" in res.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile", "inway"]
    assert list((tmp_path / "inway").iterdir()) == [tmp_path / "inway" / "report.md"]


def test_a_bad_command_log_is_refused_before_the_frames_are_measured(tmp_path):
    from coast_vision.sample_images import sample_path

    ramp = str(sample_path("camera", "ramp"))
    log = tmp_path / "log.csv"
    log.write_text("frame,x_t_mm,x_b_mm,x_d_mm\n0,0.1,40,200\n0.5,0.2,40,200\n")
    r = CliRunner()
    res = r.invoke(cli, ["discrepancy", "--frames", ramp, "--mm-per-px", "0.1", "--log", str(log)])
    assert res.exit_code == 1, res.output
    assert "whole numbers" in res.stderr and "3 (frame 0.5)" in res.stderr
    assert "measuring" not in res.stderr
    dcm = str(sample_path("carm", "dicom_path.dcm"))
    res = r.invoke(cli, ["discrepancy", "--frames", ramp, "--mm-per-px", "0.06", "--log", dcm])
    assert res.exit_code == 1 and "Traceback" not in res.output
    assert "dicom_path.dcm: cannot read ('utf-8' codec" in res.stderr


def test_frames_without_pixel_spacing_are_a_usage_error(tmp_path):
    """--frames of PNGs without --mm-per-px: exit 2 with what to pass, as walls, tip and plan
    say it (it was exit 1)."""
    from coast_vision.sample_images import sample_path

    log = tmp_path / "log.csv"
    log.write_text("frame,x_t_mm,x_b_mm,x_d_mm\n0,0.1,40,200\n")
    res = CliRunner().invoke(cli, ["discrepancy", "--frames", str(sample_path("camera", "ramp")),
                                   "--log", str(log)])
    assert res.exit_code == 2, res.output
    assert "no pixel spacing for the camera frames; pass --mm-per-px" in res.stderr
