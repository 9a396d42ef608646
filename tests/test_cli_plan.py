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
    # a usage error, as in `coast walls` (the command line must give it), and no folder left
    assert r.exit_code == 2 and "--mm-per-px" in r.output and "Traceback" not in r.output
    assert not (tmp_path / "o2").exists()
    r = run("run", "no_such_recipe", png, "--out", tmp_path / "o3")
    assert r.exit_code == 1 and "installed recipes: aorta_to_plan" in r.output


def test_run_roi_and_frame_win_over_the_recipe_and_are_recorded(tmp_path):
    """--roi and --frame override the recipe's [ingest] and land in plan.json's copy of the
    recipe settings; an ROI off the frame is a usage error (exit 2, as in `coast walls`) with
    what to do, not a traceback, and leaves no folder."""
    png, start, mm = demo_inputs()
    args = ("run", "aorta_to_plan", png, "--start", f"{start[0]},{start[1]}", "--mm-per-px", mm)
    r = run(*args, "--out", tmp_path / "o", "--roi", "20,20,620,620", "--frame", "-1")
    assert r.exit_code == 0, r.output
    side = json.loads((tmp_path / "o" / "plan.json").read_text())
    ingest = side["inputs"]["recipe"]["settings"]["ingest"]
    assert ingest["roi"] == [20, 20, 620, 620] and ingest["frame"] == -1
    assert side["inputs"]["source"]["frame"] == 0  # the one frame of a PNG
    r = run(*args, "--out", tmp_path / "o2", "--roi", "700,700,900,900")
    assert r.exit_code == 2 and "--roi" in r.output and "inside the frame" in r.output
    assert not (tmp_path / "o2").exists()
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


def runs(*args):
    """Invoke with stdout and stderr apart (click 8.2+)."""
    return CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False)


def _plan_files(d):
    return sorted(p.name for p in d.iterdir())


@pytest.mark.parametrize(
    "make, out, plot, says",
    [
        (lambda d: (d / "px.json").mkdir(), "px.csv", None, r"px\.json: a folder of that name"),
        (lambda d: (d / "notes.txt").write_text("mine"), "py.csv", "notes.txt/p.png",
         r"notes\.txt is a file, not a folder"),
    ],
)
def test_plan_output_path_errors_exit_1_and_write_nothing(tmp_path, monkeypatch, make, out,
                                                          plot, says):
    """A sidecar whose name is a folder, a --plot under a file: `error: ...` exit 1, said
    before any work, and no plan CSV without its sidecar (was: a traceback after writing)."""
    monkeypatch.chdir(tmp_path)
    make(tmp_path)
    before = _plan_files(tmp_path)
    r = runs("plan", *SEED_ARGS, "--out", out, *(("--plot", plot) if plot else ()))
    assert r.exit_code == 1, r.output
    assert r.stderr.startswith("error: cannot write ") and "Traceback" not in r.output
    import re

    assert re.search(says, r.stderr)
    assert _plan_files(tmp_path) == before


def test_plan_into_a_folder_without_write_permission_exits_1_before_any_work(
        tmp_path, monkeypatch, read_only_folder):
    """No permission in --out's folder: `error: cannot write ...: no permission to write in
    ...`, exit 1, nothing written anywhere (the check runs before the plan is made)."""
    ro = read_only_folder
    monkeypatch.chdir(tmp_path)
    r = runs("plan", *SEED_ARGS, "--out", ro / "p.csv", "--plot", "p.png")
    assert r.exit_code == 1, r.output
    assert r.stderr == f"error: cannot write {ro / 'p.csv'}: no permission to write in {ro}\n"
    assert _plan_files(ro) == [] and _plan_files(tmp_path) == ["ro"]


def test_plan_refuses_a_plot_suffix_it_cannot_write_before_any_work(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for name in ("pz.xyz", "pz"):
        r = runs("plan", *SEED_ARGS, "--out", "pz.csv", "--plot", name)
        assert r.exit_code == 2, r.output
        assert "--plot" in r.stderr and ".png, .svg or .pdf" in r.stderr
    assert _plan_files(tmp_path) == []
    r = runs("plan", *SEED_ARGS, "--out", "pz.csv", "--plot", "pz.SVG")
    assert r.exit_code == 0, r.output
    assert (tmp_path / "pz.SVG").read_text().lstrip().startswith("<?xml")
    r = runs("plan", *SEED_ARGS, "--out", "pz.csv", "--plot", "pz.json")
    assert r.exit_code == 2


def test_plan_write_failure_leaves_none_of_its_files(tmp_path, disk_full_at):
    """The disk fails at the figure (the last rename): exit 1 with the reason, and neither the
    CSV nor the JSON already renamed is left (nor a temporary file)."""
    disk_full_at(".png")
    r = runs("plan", *SEED_ARGS, "--out", tmp_path / "p.csv", "--plot", tmp_path / "p.png")
    assert r.exit_code == 1, r.output
    assert "No space left on device" in r.stderr and "none of p.csv, p.json, p.png" in r.stderr
    assert _plan_files(tmp_path) == []


def test_run_output_errors_are_said_before_any_work(tmp_path):
    """OUT under a file, a folder named plan.json in OUT: `error: ...` exit 1 before the wall
    stage runs (no progress line), and nothing written (was: a traceback, and the files before
    the one that failed written)."""
    png, start, mm = demo_inputs()
    args = ("run", "aorta_to_plan", png, "--start", f"{start[0]},{start[1]}", "--mm-per-px", mm)
    (tmp_path / "notes.txt").write_text("mine")
    r = runs(*args, "--out", tmp_path / "notes.txt" / "r")
    assert r.exit_code == 1 and "notes.txt is a file, not a folder" in r.stderr
    assert "walls:" not in r.stderr and "Traceback" not in r.output
    out = tmp_path / "o"
    (out / "plan.json").mkdir(parents=True)
    r = runs(*args, "--out", out)
    assert r.exit_code == 1 and "plan.json: a folder of that name is in the way" in r.stderr
    assert "walls:" not in r.stderr
    assert _plan_files(out) == ["plan.json"]


def test_run_write_failure_leaves_no_plan(tmp_path, disk_full_at, earlier_run):
    """The disk fails at plan.png: exit 1, none of the five files left (not this run's, not an
    earlier run's), the user's own file kept."""
    png, start, mm = demo_inputs()
    out = tmp_path / "o"
    out.mkdir()
    earlier_run(out)
    disk_full_at("plan.png")
    r = runs("run", "aorta_to_plan", png, "--start", f"{start[0]},{start[1]}", "--mm-per-px", mm,
             "--out", out)
    assert r.exit_code == 1, r.output
    assert "cannot write" in r.stderr and "No space left on device" in r.stderr
    assert _plan_files(out) == ["notes.txt"]


def test_run_bad_mechanism_is_refused_before_any_work(tmp_path):
    png, start, mm = demo_inputs()
    bad = tmp_path / "notes.txt"
    bad.write_text("shopping = ['milk']\n")
    r = runs("run", "aorta_to_plan", png, "--start", f"{start[0]},{start[1]}", "--mm-per-px", mm,
             "--out", tmp_path / "o", "--mechanism", bad)
    assert r.exit_code == 1 and "notes.txt" in r.stderr and "shopping" in r.stderr
    assert "walls:" not in r.stderr and "ingest:" not in r.stderr
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("cmd", ["run", "plan"])
def test_help_shows_the_coordinate_formats(cmd):
    r = runs(cmd, "--help")
    assert r.exit_code == 0
    assert "--start X,Y" in r.stdout and "--start TEXT" not in r.stdout
    if cmd == "run":
        assert "--roi X0,Y0,X1,Y1" in r.stdout


def _cut_frame(tmp_path):
    """The seed frame cropped to x, y >= 250: its bend runs off the frame's top edge."""
    import cv2

    png, start, mm = demo_inputs()
    img = cv2.imread(str(png), cv2.IMREAD_UNCHANGED)
    dest = tmp_path / "cut.png"
    cv2.imwrite(str(dest), img[250:, 250:])
    return dest, (start[0] - 250, start[1] - 250), mm


def test_a_plan_of_a_cut_bend_says_so_in_every_record(tmp_path):
    """A bend that runs off the view: `coast run` exits 0 with a plan of what is visible, and
    says so: a stderr warning that the plan covers only that part, "theta >=" on stdout,
    bend_cut in --json's path and in plan.json's path_estimate (was: only a, delta, theta, turn
    and the stds), recorded as `coast plan --from-image` records it."""
    frame, start, mm = _cut_frame(tmp_path)
    xy = f"{start[0]},{start[1]}"
    r = runs("run", "aorta_to_plan", frame, "--start", xy, "--mm-per-px", mm,
             "--out", tmp_path / "o")
    assert r.exit_code == 0, r.output
    assert "warning: it covers only the" in r.stderr and "of the bend in view" in r.stderr
    assert "theta >= " in r.stdout and "lower bound" in r.stdout
    # the progress line too (it said "theta = " where stdout said "theta >= ")
    assert "walls: a = " in r.stderr and "theta >= " in r.stderr and "theta = " not in r.stderr
    r = runs("run", "aorta_to_plan", frame, "--start", xy, "--mm-per-px", mm,
             "--out", tmp_path / "o", "--json")
    path = json.loads(r.stdout)["path"]
    assert path["bend_cut"] is True and path["entry_guessed"] is False
    assert path["start_source"] == "given" and any("lower bound" in w for w in path["warnings"])
    assert path["theta_deg"] < 35.0  # truth 40.45: a lower bound indeed
    run_est = json.loads((tmp_path / "o" / "plan.json").read_text())["inputs"]["path_estimate"]
    assert run_est["bend_cut"] is True and run_est["entry_guessed"] is False
    assert run_est["start_source"] == "given"

    r = runs("plan", "--from-image", frame, "--start", xy, "--mm-per-px", mm,
             "--out", tmp_path / "p.csv", "--json")
    assert r.exit_code == 0, r.output
    assert "warning: the plan: it covers only the" in r.stderr
    assert json.loads(r.stdout)["path_estimate"] == path
    side = json.loads((tmp_path / "p.json").read_text())
    assert side["inputs"]["path_estimate"] == run_est
    assert side["inputs"]["mm_per_px_source"] == "user"


def test_a_plan_on_a_guessed_entry_says_so(tmp_path):
    from coast_vision.sample_images import sample_path

    png = sample_path("carm", "right_wire.png")
    mm = json.loads(sample_path("carm", "right_wire.json").read_text())["mm_per_px"]
    r = runs("run", "aorta_to_plan", png, "--out", tmp_path / "b", "--mm-per-px", mm,
             "--rolled", "--json")
    assert r.exit_code == 0, r.output
    path = json.loads(r.stdout)["path"]
    assert path["entry_guessed"] is True and path["start_source"] != "given"
    side = json.loads((tmp_path / "b" / "plan.json").read_text())
    assert side["inputs"]["path_estimate"]["entry_guessed"] is True
    assert "guessed entry" in r.stderr


def test_demo_says_where_its_spacing_came_from_and_what_it_wrote_once(tmp_path):
    """The demo's mm/px comes from the sample's truth JSON, not the user; each file is said
    once (on stdout), not once more on stderr."""
    r = runs("demo", "--out", tmp_path / "d")
    assert r.exit_code == 0, r.output
    assert "from user" not in r.stderr and "0.35 mm/px from sample truth" in r.stderr
    assert "from its truth JSON" in r.stderr
    assert "wrote" not in r.stderr
    for name in OUTPUT_FILES:
        assert r.stdout.count(str(tmp_path / "d" / name)) == 1 + (name.endswith(".png"))
    pj = json.loads((tmp_path / "d" / "path.json").read_text())
    assert pj["mm_per_px_source"] == "sample truth"


@pytest.mark.parametrize("cmd", [
    ("walls", "{png}"),
    ("plan", "--from-image", "{png}", "--out", "{tmp}/p/plan.csv"),
    ("run", "aorta_to_plan", "{png}", "--out", "{tmp}/r"),
])
def test_a_frame_without_spacing_is_a_usage_error_in_every_command_that_reads_one(tmp_path, cmd):
    """No pixel spacing, a start off the frame: what only the command line can fix is exit 2
    with the option to give, in each command that reads a path off a frame (they differed:
    `coast walls` 2, `coast plan --from-image` and `coast run` 1), and no output is left."""
    png, start, mm = demo_inputs()
    args = [a.format(png=png, tmp=tmp_path) for a in cmd]
    r = run(*args)
    assert r.exit_code == 2 and "carries no pixel spacing" in r.output and "--mm-per-px" in r.output
    r = run(*args, "--mm-per-px", mm, "--start", "5000,5000")
    assert r.exit_code == 2 and "--start" in r.output and "outside the 640x640 px frame" in r.output
    assert list(tmp_path.iterdir()) == []


def test_run_says_the_files_a_folder_skips_as_warnings(tmp_path):
    """`coast run` on a folder with a file that is not a frame: one "warning:" line, as
    `coast walls` says it, not Python's warning with its source line."""
    import shutil

    png, start, mm = demo_inputs()
    src = tmp_path / "frames"
    src.mkdir()
    shutil.copy(png, src / "a.png")
    (src / "notes.txt").write_text("not a frame")
    r = CliRunner().invoke(
        cli, ["run", "aorta_to_plan", str(src), "--out", str(tmp_path / "o"), "--mm-per-px",
              str(mm), "--start", f"{start[0]},{start[1]}"], catch_exceptions=False)
    assert r.exit_code == 0, r.output
    lines = [ln for ln in r.stderr.splitlines() if "notes.txt" in ln]
    assert len(lines) == 1 and lines[0].startswith("warning: "), r.stderr
    assert "Warning:" not in r.stderr and "pipeline.py" not in r.stderr


@pytest.mark.parametrize("name, text, says", [
    ("nan.json", '{"a_mm": NaN, "delta_mm": 100, "theta_deg": 30, "turn": "left"}',
     "nan.json: a_mm must be a finite number, got nan"),
    ("forty.json", '{"a_mm": "forty", "delta_mm": 100, "theta_deg": 30, "turn": "left"}',
     "forty.json: a_mm must be a finite number, got 'forty'"),
    ("frame.dcm", b"\x00" * 128 + b"DICM\x02\x00\x00\x00UL\x04\x00\xc8\x00\x00\x00\xff\xfe",
     "frame.dcm: not a text file (UTF-8)"),
])
def test_plan_refuses_a_bad_path_file_with_exit_1_and_writes_nothing(tmp_path, monkeypatch, name,
                                                                     text, says):
    """A NaN a_mm planned the arc alone (exit 0); a text number and a frame given as --path
    were tracebacks."""
    monkeypatch.chdir(tmp_path)
    f = tmp_path / name
    f.write_bytes(text if isinstance(text, bytes) else text.encode())
    r = runs("plan", "--path", name, "--out", "p/o.csv")
    assert r.exit_code == 1, r.output
    assert r.stderr.startswith(f"error: {says}") and "Traceback" not in r.output
    assert not (tmp_path / "p").exists()


@pytest.mark.parametrize("path_args", [
    ["--a", "1e9", "--delta", "100", "--theta", "10"],
    ["--a", "1e12", "--delta", "100", "--theta", "10"],
    ["--a", "40", "--delta", "1e10", "--theta", "10"],
])
def test_plan_of_a_path_longer_than_the_wire_exits_1_without_making_rows(tmp_path, monkeypatch,
                                                                         path_args):
    """--a 1e9 ran out of memory making its rows (numpy's ArrayMemoryError, 30 GiB); now the
    x_d travel is checked first, as --a 5000 was after the rows."""
    monkeypatch.chdir(tmp_path)

    def no_rows(*a, **k):
        raise AssertionError("rows were sampled")

    monkeypatch.setattr("coast_vision.planner._time_moves", no_rows)
    r = runs("plan", *path_args, "--turn", "left", "--out", "p/y.csv")
    assert r.exit_code == 1, r.output
    assert r.stderr.startswith("error: x_d would go above its max 1500 mm: first at path arc "
                               "length 1500.0 mm (segment ")
    assert "by up to " in r.stderr and "Traceback" not in r.output
    assert _plan_files(tmp_path) == []


@pytest.mark.parametrize("name", ["", "  "])
def test_plan_refuses_an_empty_out_name_as_a_usage_error(tmp_path, monkeypatch, name):
    """--out "" was a ValueError traceback (PosixPath('.') has an empty name)."""
    monkeypatch.chdir(tmp_path)
    r = CliRunner().invoke(cli, ["plan", *SEED_ARGS, "--out", name])
    assert r.exit_code == 2, r.output
    assert "--out" in r.stderr and "an empty file name" in r.stderr
    assert r.exception is None or isinstance(r.exception, SystemExit)
    assert _plan_files(tmp_path) == []


def test_plan_from_image_takes_an_roi(tmp_path):
    """--roi with --from-image, as the wall stage's messages ask for (coast plan had none):
    the seed frame's bend cut by an ROI reads as a cut bend; --roi without --from-image is a
    usage error."""
    from coast_vision.sample_images import sample_path

    dcm = sample_path("carm", "dicom_path.dcm")  # truth: a 35 mm, delta 120 mm, theta 55 deg
    r = runs("plan", "--from-image", dcm, "--start", "29,406", "--roi", "0,300,300,450",
             "--out", tmp_path / "p.csv", "--json")
    assert r.exit_code == 0, r.output
    est = json.loads(r.stdout)["path_estimate"]
    assert est["bend_cut"] is True and est["theta_deg"] < 50.0
    assert est["delta_mm"] == pytest.approx(120.0, rel=0.02)
    side = json.loads((tmp_path / "p.json").read_text())
    assert side["inputs"]["path_estimate"]["roi_px"] == [0, 300, 300, 450]
    r = runs("plan", "--a", 40, "--delta", 160, "--theta", 40, "--turn", "left",
             "--roi", "0,0,10,10", "--out", tmp_path / "q.csv")
    assert r.exit_code == 2 and "--roi and --mm-per-px go with --from-image" in r.stderr


def test_run_not_rolled_wins_over_a_recipe_s_rolled(tmp_path):
    """A recipe with [plan] rolled = true: the seed's left turn is refused (the rolled wire
    bends right), and --not-rolled turns it off from the command line (--rolled was a flag
    only, so a recipe's true could not be undone)."""
    from coast_vision.pipeline import list_recipes

    src = {r.name: r for r in list_recipes()}["aorta_to_plan"].file
    body = open(src).read()
    assert "rolled = false" in body
    (tmp_path / "rolled.toml").write_text(body.replace("rolled = false", "rolled = true"))
    png, start, mm = demo_inputs()
    args = ("run", tmp_path / "rolled.toml", png, "--start", f"{start[0]},{start[1]}",
            "--mm-per-px", mm)
    r = runs(*args, "--out", tmp_path / "a")
    assert r.exit_code == 1 and "rolled" in r.stderr
    r = runs(*args, "--out", tmp_path / "b", "--not-rolled")
    assert r.exit_code == 0, r.output
    side = json.loads((tmp_path / "b" / "plan.json").read_text())
    assert side["inputs"]["recipe"]["settings"]["plan"]["rolled"] is False


def test_a_recipe_roi_off_the_frame_is_said_as_the_recipe_s(tmp_path):
    """[ingest] roi off the frame: exit 1 naming the recipe's key (it was a usage error, as if
    the command line were wrong); --roi off the frame stays a usage error (exit 2)."""
    from coast_vision.pipeline import list_recipes

    src = {r.name: r for r in list_recipes()}["aorta_to_plan"].file
    body = open(src).read()
    assert body.count("roi = []") == 1
    (tmp_path / "r.toml").write_text(body.replace("roi = []", "roi = [1000, 1000, 2000, 2000]"))
    png, start, mm = demo_inputs()
    r = runs("run", tmp_path / "r.toml", png, "--mm-per-px", mm, "--out", tmp_path / "a")
    assert r.exit_code == 1 and "the recipe's [ingest] roi: fix it there" in r.stderr
    assert "Usage:" not in r.stderr
    r = runs("run", "aorta_to_plan", png, "--mm-per-px", mm, "--roi", "1000,1000,2000,2000",
             "--out", tmp_path / "b")
    assert r.exit_code == 2 and "--roi" in r.stderr
