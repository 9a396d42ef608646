"""CLI tests: coast plan, coast run, coast pipelines, coast demo."""

from __future__ import annotations

import json

import pytest
from click.testing import CliRunner

from coast_vision import model
from coast_vision.cli.main import cli
from coast_vision.pipeline import OUTPUT_FILES, demo_inputs
from coast_vision.planner import COUNT_COLUMNS, CSV_COLUMNS, file_sha256

SEED_ARGS = ["--a", "40", "--delta", "159.6", "--theta", "40.45", "--turn", "left"]


def run(*args):
    return CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False)


def test_plan_from_parameters(tmp_path):
    out = tmp_path / "plan.csv"
    r = run("plan", *SEED_ARGS, "--out", out, "--plot", tmp_path / "plan.png")
    assert r.exit_code == 0, r.output
    assert out.read_text().splitlines()[0] == ",".join(CSV_COLUMNS)
    side = json.loads((tmp_path / "plan.json").read_text())
    assert side["inputs"]["path"] == {
        "a_mm": 40.0,
        "delta_mm": 159.6,
        "theta_deg": 40.45,
        "turn": "left",
    }
    assert side["csv"]["sha256"] == file_sha256(out)
    assert (tmp_path / "plan.png").stat().st_size > 10000
    assert "strategy hold" in r.output and "free" in r.output


def test_plan_json_counts_and_rate(tmp_path):
    out = tmp_path / "p.csv"
    r = run("plan", *SEED_ARGS, "--out", out, "--counts", "--rate-hz", 50, "--json")
    assert r.exit_code == 0, r.output
    data = json.loads(r.output)
    assert data["summary"]["rate_hz"] == 50.0
    assert data["files"]["csv"] == str(out)
    header = out.read_text().splitlines()[0].split(",")
    assert header == list(CSV_COLUMNS) + list(COUNT_COLUMNS)
    assert data["predicted"]["conforming"]["max_deviation_mm"] < 0.1


def test_plan_strategy_track_free(tmp_path):
    r = run("plan", *SEED_ARGS, "--strategy", "track_free", "--out", tmp_path / "p.csv", "--json")
    assert r.exit_code == 0, r.output
    data = json.loads(r.output)
    assert data["strategy"]["name"] == "track_free"
    assert data["predicted"]["free"]["max_deviation_mm"] < 0.1
    assert "arc_track" in (tmp_path / "p.csv").read_text()


def test_plan_from_path_file(tmp_path):
    pf = tmp_path / "two_bends.toml"
    pf.write_text(
        '[[segment]]\ntype = "straight"\nlength_mm = 20\n'
        '[[segment]]\ntype = "arc"\nradius_mm = 90\nangle_deg = 35\nturn = "left"\n'
        '[[segment]]\ntype = "straight"\nlength_mm = 25\n'
        '[[segment]]\ntype = "arc"\nradius_mm = 70\nangle_deg = 45\nturn = "left"\n'
    )
    r = run("plan", "--path", pf, "--out", tmp_path / "p.csv", "--json")
    assert r.exit_code == 0, r.output
    data = json.loads(r.output)
    assert data["predicted"]["conforming"]["max_deviation_mm"] < 0.1
    side = json.loads((tmp_path / "p.json").read_text())
    assert side["inputs"]["path"]["sha256"] == file_sha256(pf)


def test_plan_from_image(tmp_path):
    png, start, mm = demo_inputs()
    r = run(
        "plan",
        "--from-image",
        png,
        "--start",
        f"{start[0]},{start[1]}",
        "--mm-per-px",
        mm,
        "--out",
        tmp_path / "p.csv",
    )
    assert r.exit_code == 0, r.output
    side = json.loads((tmp_path / "p.json").read_text())
    assert side["inputs"]["source"]["sha256"] == file_sha256(png)
    assert side["path"]["segments"][1]["radius_mm"] == pytest.approx(159.6, rel=0.01)


def test_plan_errors_exit_1_with_the_reason(tmp_path):
    r = run(
        "plan",
        "--a",
        40,
        "--delta",
        159.6,
        "--theta",
        40.45,
        "--turn",
        "right",
        "--out",
        tmp_path / "p.csv",
    )
    assert r.exit_code == 1
    assert "error: " in r.output and "roll the wire 180 deg" in r.output
    assert not (tmp_path / "p.csv").exists()
    mech = tmp_path / "rig.toml"
    mech.write_text(
        model.default_mechanism_path().read_text().replace("max_mm = 5.0", "max_mm = 0.5")
    )
    r = run("plan", *SEED_ARGS, "--mechanism", mech, "--out", tmp_path / "p.csv")
    assert r.exit_code == 1
    assert "x_t would go above its max 0.5 mm" in r.output and "Traceback" not in r.output
    r = run("plan", *SEED_ARGS, "--strategy", "error", "--out", tmp_path / "p.csv")
    assert r.exit_code == 1 and "x_b would go above its max 75 mm" in r.output


@pytest.mark.parametrize(
    "args",
    [
        ["--a", "40", "--out", "p.csv"],  # incomplete
        [*SEED_ARGS, "--path", "x.toml", "--out", "p.csv"],  # two sources
        [*SEED_ARGS],  # no --out
        [*SEED_ARGS, "--out", "p.csv", "--turn", "up"],  # bad choice
        [*SEED_ARGS, "--out", "p.csv", "--start", "1,2"],  # --start needs image
    ],
)
def test_plan_usage_errors_exit_2(tmp_path, args):
    r = CliRunner().invoke(cli, ["plan", *args])
    assert r.exit_code == 2, r.output


def test_pipelines_lists_the_recipe():
    r = run("pipelines")
    assert r.exit_code == 0 and r.output.startswith("aorta_to_plan")
    data = json.loads(run("pipelines", "--json").output)
    assert [d["name"] for d in data] == ["aorta_to_plan", "tube_phantom"]


def test_run_recipe_by_name(tmp_path):
    png, start, mm = demo_inputs()
    r = run(
        "run",
        "aorta_to_plan",
        png,
        "--out",
        tmp_path / "o",
        "--start",
        f"{start[0]},{start[1]}",
        "--mm-per-px",
        mm,
    )
    assert r.exit_code == 0, r.output
    for name in OUTPUT_FILES:
        assert (tmp_path / "o" / name).is_file()
        assert str(tmp_path / "o" / name) in r.output
    r = run("run", "aorta_to_plan", png, "--out", tmp_path / "o2")
    assert r.exit_code == 1 and "--mm-per-px" in r.output
    r = run("run", "no_such_recipe", png, "--out", tmp_path / "o3")
    assert r.exit_code == 1 and "installed recipes: aorta_to_plan" in r.output


def test_run_roi_and_frame_win_over_the_recipe_and_are_recorded(tmp_path):
    """--roi and --frame override the recipe's [ingest] and land in plan.json's copy of the
    recipe settings; an ROI off the frame is exit 1 with what to do, not a traceback."""
    png, start, mm = demo_inputs()
    args = ("run", "aorta_to_plan", png, "--start", f"{start[0]},{start[1]}", "--mm-per-px", mm)
    r = run(*args, "--out", tmp_path / "o", "--roi", "20,20,620,620", "--frame", "-1")
    assert r.exit_code == 0, r.output
    side = json.loads((tmp_path / "o" / "plan.json").read_text())
    ingest = side["inputs"]["recipe"]["settings"]["ingest"]
    assert ingest["roi"] == [20, 20, 620, 620] and ingest["frame"] == -1
    assert side["inputs"]["source"]["frame"] == 0  # the one frame of a PNG
    r = run(*args, "--out", tmp_path / "o2", "--roi", "700,700,900,900")
    assert r.exit_code == 1 and "inside the frame" in r.output
    assert not (tmp_path / "o2" / "plan.csv").exists()
    r = run(*args, "--out", tmp_path / "o3", "--roi", "9,9,3,3")
    assert r.exit_code == 2 and "X0<X1" in r.output


def test_run_right_turn_needs_rolled(tmp_path):
    from coast_vision.sample_images import sample_path

    png = sample_path("carm", "right_wire.png")
    mm = json.loads(sample_path("carm", "right_wire.json").read_text())["mm_per_px"]
    r = run("run", "aorta_to_plan", png, "--out", tmp_path / "a", "--mm-per-px", mm)
    assert r.exit_code == 1 and "roll the wire 180 deg" in r.output
    r = run(
        "run",
        "aorta_to_plan",
        png,
        "--out",
        tmp_path / "b",
        "--mm-per-px",
        mm,
        "--rolled",
        "--json",
    )
    assert r.exit_code == 0, r.output
    side = json.loads((tmp_path / "b" / "plan.json").read_text())
    assert side["settings"]["rolled"] is True and side["bend_side"] == "right"
    assert side["predicted"]["conforming"]["max_deviation_mm"] < 0.1


def test_demo_says_what_it_wrote_where(tmp_path):
    r = run("demo", "--out", tmp_path / "d")
    assert r.exit_code == 0, r.output
    for name in OUTPUT_FILES:
        assert str(tmp_path / "d" / name) in r.output
    assert "delta = 159" in r.output
