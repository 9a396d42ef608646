"""Tests of coast_vision.pipeline: recipes, the main job, the demo."""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import re
import tomllib

import cv2
import numpy as np
import pytest

from coast_vision import __version__, model
from coast_vision.errors import NoVesselFound, PlanError, SettingsError
from coast_vision.pipeline import (
    OUTPUT_FILES,
    ExportSettings,
    IngestSettings,
    PathSettings,
    _start_direction,
    demo_inputs,
    estimate_path,
    list_recipes,
    load_recipe,
    load_settings_table,
    run_demo,
    run_recipe,
)
from coast_vision.planner import CSV_COLUMNS, PlanSettings, file_sha256
from coast_vision.sample_images import sample_path
from coast_vision.walls import WallSettings


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo")
    lines: list[str] = []
    res = run_demo(out, progress=lines.append)
    return res, out, lines


def _recipe_toml() -> dict:
    info = {r.name: r for r in list_recipes()}["aorta_to_plan"]
    with open(info.file, "rb") as fh:
        return tomllib.load(fh)


def test_installed_recipe_is_listed_and_loads():
    names = [r.name for r in list_recipes()]
    assert "aorta_to_plan" in names
    rec = load_recipe("aorta_to_plan")
    assert rec.stages == ("ingest", "walls", "path", "plan")
    assert isinstance(rec.walls, WallSettings) and isinstance(rec.plan, PlanSettings)
    assert rec.plan.strategy == "hold"


@pytest.mark.parametrize(
    "table, cls",
    [
        ("ingest", IngestSettings),
        ("walls", WallSettings),
        ("path", PathSettings),
        ("plan", PlanSettings),
        ("export", ExportSettings),
    ],
)
def test_recipe_writes_out_every_stage_setting(table, cls):
    data = _recipe_toml()
    assert set(data[table]) == {f.name for f in dataclasses.fields(cls)}
    if table != "walls":  # the walls stage owns its defaults; the recipe's values are what runs
        assert getattr(load_recipe("aorta_to_plan"), table) == cls()


def test_recipe_unknown_key_and_table(tmp_path):
    src = {r.name: r for r in list_recipes()}["aorta_to_plan"].file
    body = open(src).read()
    bad = tmp_path / "r.toml"
    bad.write_text(body.replace("canny_low = 20.0", "cany_low = 20.0"))
    with pytest.raises(SettingsError, match="cany_low"):
        load_recipe(bad)
    bad.write_text(body + "\n[tip]\nx = 1\n")
    with pytest.raises(SettingsError, match="unknown table.*tip"):
        load_recipe(bad)
    with pytest.raises(SettingsError, match="no recipe named 'nope'.*aorta_to_plan"):
        load_recipe("nope")


def test_tube_phantom_recipe_is_the_table_docs_real_frames_shows():
    """The installed thin-tube recipe loads (every key a WallSettings field), runs the default
    job's stages, and its [walls] table is the one docs/real_frames.md prints, value for value
    (the doc's copy cannot drift from what the benchmark and --settings use)."""
    import re
    from pathlib import Path

    rec = load_recipe("tube_phantom")
    assert rec.stages == ("ingest", "walls", "path", "plan")
    table = load_settings_table("tube_phantom", "walls")
    assert {k: getattr(rec.walls, k) for k in table} == {
        k: (tuple(v) if isinstance(v, list) else v) for k, v in table.items()}
    assert rec.walls.soft_edge_blur_px == () and rec.walls.max_width_mm == 6.0
    assert rec.path == PathSettings() and rec.plan == PlanSettings()  # not written: defaults
    doc = (Path(__file__).resolve().parents[1] / "docs" / "real_frames.md").read_text()
    block = re.search(r"```toml\n(.*?)```", doc, re.S).group(1)
    assert tomllib.loads(block)["walls"] == table


def test_load_settings_table_from_a_file_a_bare_file_or_a_recipe(tmp_path):
    f = tmp_path / "w.toml"
    f.write_text("[walls]\ncanny_low = 15.0\n[plan]\nrate_hz = 10.0\n")
    assert load_settings_table(f, "walls") == {"canny_low": 15.0}
    f.write_text("canny_low = 12.0\n")  # one stage's keys at the top level
    assert load_settings_table(f, "walls") == {"canny_low": 12.0}
    assert load_settings_table("aorta_to_plan", "walls")["canny_low"] == 20.0
    f.write_text("walls = 3\n")
    with pytest.raises(SettingsError, match=r"\[walls\] must be a table"):
        load_settings_table(f, "walls")
    with pytest.raises(SettingsError, match="no recipe named 'tubes'.*tube_phantom"):
        load_settings_table("tubes", "walls")
    with pytest.raises(SettingsError, match="tubes.toml does not exist"):
        load_settings_table(tmp_path / "tubes.toml", "walls")


def test_load_settings_table_refuses_what_it_would_leave_unread(tmp_path):
    """A folder is said to be one (it was 'does not exist'); a file that is not UTF-8 text is a
    SettingsError (it was a UnicodeDecodeError); a misspelt table or a key beside [walls] is
    refused with the close spelling (they were silently left unread). A recipe without [walls]
    keeps the defaults."""
    folder = tmp_path / "dir.toml"
    folder.mkdir()
    with pytest.raises(SettingsError, match=r"dir.toml is a folder, not a settings file"):
        load_settings_table(folder, "walls")
    with pytest.raises(SettingsError, match=r"recipe file .*dir.toml is a folder"):
        load_recipe(folder)  # (coast run dir.toml)
    f = tmp_path / "w.toml"
    f.write_bytes("# réglages\ncanny_low = 12.0\n".encode("latin-1"))
    for load in (lambda: load_settings_table(f, "walls"), lambda: load_recipe(f)):
        with pytest.raises(SettingsError, match=r"cannot read .*w.toml: not UTF-8 text"):
            load()
    for text, said in (("[wals]\ncanny_low = 15.0\n", r"wals \(did you mean 'walls'\?\)"),
                       ("[walls]\ncanny_low = 15.0\n[plann]\nrate_hz = 1.0\n",
                        r"plann \(did you mean 'plan'\?\)"),
                       ("canny_high = 40.0\n[walls]\ncanny_low = 15.0\n", r"canny_high")):
        f.write_text(text)
        with pytest.raises(SettingsError, match=rf"w.toml: unknown table\(s\) or key\(s\) {said}"):
            load_settings_table(f, "walls")
    f.write_text("[recipe]\nname = 'r'\n[plan]\nrate_hz = 10.0\n")
    assert load_settings_table(f, "walls") == {}


def test_demo_writes_the_five_files(demo):
    res, out, lines = demo
    assert set(res.files) == set(OUTPUT_FILES)
    for name in OUTPUT_FILES:
        assert (out / name).stat().st_size > 0
    for png in ("overlay.png", "plan.png"):
        img = cv2.imread(str(out / png))
        assert img is not None and img.shape[0] > 300
    assert any(line.startswith("walls:") for line in lines)


def test_demo_path_matches_the_sample_truth(demo):
    res, out, _ = demo
    truth = json.loads(sample_path("carm", "seed_path.json").read_text())
    pj = json.loads((out / "path.json").read_text())
    assert pj["delta_mm"] == pytest.approx(truth["delta_mm"], rel=0.01)
    assert pj["theta_deg"] == pytest.approx(truth["theta_deg"], abs=0.5)
    assert pj["a_mm"] == pytest.approx(truth["a_mm"], abs=1.0)
    assert pj["planner_path"]["segments"][1]["radius_mm"] == pytest.approx(pj["delta_mm"])


def test_demo_plan_files_trace_back(demo):
    res, out, _ = demo
    side = json.loads((out / "plan.json").read_text())
    png, start, mm = demo_inputs()
    assert side["inputs"]["source"]["sha256"] == file_sha256(png)
    assert side["inputs"]["recipe"]["name"] == "aorta_to_plan"
    assert side["inputs"]["mechanism"]["sha256"] == file_sha256(model.default_mechanism_path())
    assert side["csv"]["sha256"] == file_sha256(out / "plan.csv")
    assert side["software"]["version"] == __version__
    assert side["inputs"]["start_px"] == pytest.approx(list(start), abs=1.0)
    assert side["strategy"]["name"] == "hold"
    assert side["predicted"]["conforming"]["max_deviation_mm"] < 0.1
    assert side["predicted"]["free"]["max_deviation_mm"] > 5.0
    with (out / "plan.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0]) == list(CSV_COLUMNS)
    arc = [r for r in rows if r["phase"] == "arc"]
    k = 1000.0 / side["path"]["segments"][1]["radius_mm"]
    xt = model.tendon_stroke(
        k,
        np.array([float(r["x_b_mm"]) for r in arc]),
        np.array([float(r["x_d_mm"]) for r in arc]),
        model.load_params(),
    )
    np.testing.assert_allclose([float(r["x_t_mm"]) for r in arc], xt, atol=2e-6)


def test_no_pixel_spacing_is_an_error(tmp_path):
    png = sample_path("carm", "seed_path.png")
    # a recipe run has two ways to give it; `coast walls` (estimate_path's default) only one,
    # and its --settings reads no [ingest] table
    with pytest.raises(SettingsError, match=r"--mm-per-px or set \[ingest\] mm_per_px"):
        run_recipe("aorta_to_plan", png, tmp_path)
    with pytest.raises(SettingsError, match=r"carries no pixel spacing; pass --mm-per-px$"):
        estimate_path(png)


def test_a_failure_overlay_that_cannot_be_written_is_said_in_the_error(tmp_path):
    """The wall stage's reason stays the error, with what went wrong with its overlay added
    (not an OSError that hides it); what the stage found is still on the error."""
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    truth = json.loads(sample_path("carm", "seed_path.json").read_text())
    with pytest.raises(NoVesselFound, match=r"no curved part.*\(and the overlay .*a_file.* could "
                                            r"not be written: ") as ei:
        estimate_path(sample_path("carm", "seed_path.png"), mm_per_px=truth["mm_per_px"],
                      roi=(200, 60, 330, 630), failure_overlay=blocker / "overlay.png")
    assert ei.value.seen is not None and len(ei.value.seen.walls_px) == 2


def test_a_run_whose_walls_fail_leaves_the_overlay_of_why(tmp_path, earlier_run):
    """No path in the frame (an ROI that cuts the bend off): OUT holds the failure overlay
    (a new PNG) and no earlier run's path or plan, which could be taken for this run's; the
    user's own file stays, and the message names the overlay."""
    out = tmp_path / "run"
    earlier_run(out)
    truth = json.loads(sample_path("carm", "seed_path.json").read_text())
    with pytest.raises(NoVesselFound, match=r"no curved part.*overlay\.png shows what the "
                                            r"wall stage found") as ei:
        run_recipe("aorta_to_plan", sample_path("carm", "seed_path.png"), out,
                   mm_per_px=truth["mm_per_px"], roi=(200, 60, 330, 630))
    assert ei.value.seen is not None and len(ei.value.seen.walls_px) == 2
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt", "overlay.png"]
    assert cv2.imread(str(out / "overlay.png")) is not None


def test_a_run_refuses_a_folder_with_files_of_its_names_that_no_run_wrote(tmp_path,
                                                                            earlier_run):
    """A user's own plan.csv (or a text file named overlay.png) in OUT: refused before any
    work, the file kept (a failed run removed it, a run that worked replaced it). An earlier
    run's files are taken (the run replaces them), also PNGs written before they were tagged,
    and a lone one (what a failed run of an earlier version left)."""
    from coast_vision.errors import OutputWriteError
    from coast_vision.io import is_tagged_png

    truth = json.loads(sample_path("carm", "seed_path.json").read_text())
    png = sample_path("carm", "seed_path.png")
    for name, text in (("plan.csv", "my own plan\n"), ("overlay.png", "another program's")):
        out = tmp_path / name
        out.mkdir()
        (out / name).write_text(text)
        with pytest.raises(OutputWriteError, match=rf"holds {name}, which no coast run wrote"):
            run_recipe("aorta_to_plan", png, out, mm_per_px=truth["mm_per_px"],
                       roi=(200, 60, 330, 630))
        assert (out / name).read_text() == text and len(list(out.iterdir())) == 1
    out = tmp_path / "old"
    earlier_run(out)
    cv2.imwrite(str(out / "overlay.png"), np.zeros((4, 4), np.uint8))  # untagged, beside ours
    r = run_recipe("aorta_to_plan", png, out, mm_per_px=truth["mm_per_px"],
                   start_px=tuple(truth["start_px"]))
    assert r.estimate.delta_mm == pytest.approx(truth["delta_mm"], rel=0.01)
    assert (out / "notes.txt").read_text() == "the user's own"
    lone = tmp_path / "lone"
    lone.mkdir()
    cv2.imwrite(str(lone / "overlay.png"), np.zeros((4, 4), np.uint8))
    run_recipe("aorta_to_plan", png, lone, mm_per_px=truth["mm_per_px"],
               start_px=tuple(truth["start_px"]))
    assert is_tagged_png(lone / "overlay.png") and (lone / "plan.csv").is_file()


def test_a_run_whose_plan_fails_leaves_the_walls(tmp_path, earlier_run):
    """The walls read but the plan refused (the seed path turns left, the wire rolled bends
    right): OUT holds this run's path.json and walls overlay, no plan files."""
    out = tmp_path / "run"
    earlier_run(out)
    truth = json.loads(sample_path("carm", "seed_path.json").read_text())
    with pytest.raises(PlanError, match=r"rolled.*\(no plan written; the walls' path\.json "
                                        r"and overlay\.png are in"):
        run_recipe("aorta_to_plan", sample_path("carm", "seed_path.png"), out,
                   mm_per_px=truth["mm_per_px"], start_px=tuple(truth["start_px"]),
                   rolled=True)
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt", "overlay.png", "path.json"]
    d = json.loads((out / "path.json").read_text())
    assert d["delta_mm"] == pytest.approx(truth["delta_mm"], rel=0.01)
    assert d["planner_path"] is None
    assert cv2.imread(str(out / "overlay.png")) is not None


def test_recipe_mechanism_is_relative_to_the_recipe(tmp_path):
    src = {r.name: r for r in list_recipes()}["aorta_to_plan"].file
    body = open(src).read().replace('mechanism = ""', 'mechanism = "rig.toml"')
    (tmp_path / "my.toml").write_text(body)
    mech = (
        model.default_mechanism_path()
        .read_text()
        .replace('notch_side = "left"', 'notch_side = "right"')
    )
    (tmp_path / "rig.toml").write_text(mech)
    rec = load_recipe(tmp_path / "my.toml")
    assert rec.mechanism == str((tmp_path / "rig.toml").resolve())
    png, start, mm = demo_inputs()
    with pytest.raises(PlanError, match="roll the wire 180 deg"):
        run_recipe(rec, png, tmp_path / "out", start_px=start, mm_per_px=mm)


def test_start_direction_from_heading():
    class E:
        heading_deg = -90.0  # straight up the screen
        start_px = (10.0, 50.0)
        tangent_px = ((10.0, 20.0), (0.0, 0.0))
        center_px = (-100.0, 20.0)
        turn = "left"

    np.testing.assert_allclose(_start_direction(E()), [0.0, -1.0], atol=1e-12)
    E.heading_deg = math.nan
    np.testing.assert_allclose(_start_direction(E()), [0.0, -1.0], atol=1e-12)


def test_estimate_path_says_when_theta_is_a_lower_bound(tmp_path):
    """The seed path with an ROI that cuts its bend: the progress line warns that theta is a
    lower bound; the whole frame does not."""
    src = sample_path("carm", "seed_path.png")
    said = []
    _, est = estimate_path(src, mm_per_px=0.35, roi=(0, 0, 640, 380), progress=said.append)
    assert est.bend_cut
    assert any(m.startswith("walls: warning: the bend runs off the edge of the view")
               for m in said)
    said.clear()
    _, est = estimate_path(src, mm_per_px=0.35, progress=said.append)
    assert not est.bend_cut and not any("runs off" in m for m in said)


def test_estimate_path_says_when_the_entry_is_a_guess():
    """right_wire's vessel leaves the view at both straights: without a start point the stage's
    progress line warns that the direction of travel may be reversed; with one it does not."""
    src = sample_path("carm", "right_wire.png")
    t = json.loads(sample_path("carm", "right_wire.json").read_text())
    said = []
    _, est = estimate_path(src, mm_per_px=t["mm_per_px"], progress=said.append)
    assert est.entry_guessed
    assert any(m.startswith("walls: warning: no start point given") for m in said)
    said.clear()
    estimate_path(src, mm_per_px=t["mm_per_px"], start_px=tuple(t["start_px"]),
                  progress=said.append)
    assert not any("warning" in m for m in said)


def test_a_run_with_an_roi_zooms_its_overlay_on_it(tmp_path):
    """As `coast walls --overlay` does: the overlay is the ROI's zoom box scaled up by an
    integer k (was: the whole frame), and the plan is drawn where the frame's pixels are
    (the start dot at ((S - origin) + 0.5) * k - 0.5)."""
    from coast_vision.plots.planner import _PLANNED
    from coast_vision.plots.walls import zoom_box

    png, start, mm = demo_inputs()
    roi = (250, 250, 640, 640)
    res = run_recipe("aorta_to_plan", png, tmp_path / "o", start_px=start, mm_per_px=mm,
                     roi=roi)
    ov = cv2.imread(str(tmp_path / "o" / "overlay.png"))
    x0, y0, x1, y1 = zoom_box(res.estimate.roi_px, (640, 640))
    assert (x0, y0) != (0, 0)
    k = ov.shape[1] // (x1 - x0)
    assert k >= 2 and ov.shape[:2] == (k * (y1 - y0), k * (x1 - x0))
    sx, sy = np.rint((np.array(res.estimate.start_px) - (x0, y0) + 0.5) * k - 0.5).astype(int)
    assert tuple(int(v) for v in ov[sy, sx]) == _PLANNED
    whole = run_recipe("aorta_to_plan", png, tmp_path / "w", start_px=start, mm_per_px=mm)
    assert whole.estimate.roi_px is None
    assert cv2.imread(str(tmp_path / "w" / "overlay.png")).shape[1] == 2 * 640


def test_a_run_whose_plan_fails_zooms_the_walls_overlay_on_the_roi(tmp_path):
    from coast_vision.plots.walls import zoom_box

    truth = json.loads(sample_path("carm", "seed_path.json").read_text())
    out = tmp_path / "run"
    roi = (200, 200, 640, 640)
    with pytest.raises(PlanError, match="rolled"):
        run_recipe("aorta_to_plan", sample_path("carm", "seed_path.png"), out,
                   mm_per_px=truth["mm_per_px"], start_px=tuple(truth["start_px"]),
                   rolled=True, roi=roi)
    x0, y0, x1, y1 = zoom_box(json.loads((out / "path.json").read_text())["roi_px"], (640, 640))
    ov = cv2.imread(str(out / "overlay.png"))
    k = ov.shape[1] // (x1 - x0)
    assert ov.shape[:2] == (k * (y1 - y0), k * (x1 - x0)) and (x1 - x0) < 640


def test_write_outputs_writes_all_or_none(tmp_path, monkeypatch, disk_full_at):
    """A rename that fails (the third of three) takes back the two done before it, an earlier
    file of the same name included, and leaves no temporary file."""
    import os

    from coast_vision.pipeline import OutputWriteError, write_outputs

    (tmp_path / "a.txt").write_text("earlier")
    files = [(tmp_path / n, n.encode()) for n in ("a.txt", "b.txt", "c.txt")]
    real = os.replace
    disk_full_at("c.txt")
    with pytest.raises(OutputWriteError, match=r"c\.txt: No space left on device; none of "
                                               r"a\.txt, b\.txt, c\.txt was written"):
        write_outputs(files)
    assert sorted(p.name for p in tmp_path.iterdir()) == []
    monkeypatch.setattr("coast_vision.pipeline.os.replace", real)
    write_outputs(files)
    assert [(tmp_path / n).read_text() for n in ("a.txt", "b.txt", "c.txt")] == ["a.txt",
                                                                                 "b.txt", "c.txt"]
    (tmp_path / "d.txt").mkdir()
    with pytest.raises(OutputWriteError, match="folder"):
        write_outputs([(tmp_path / "e.txt", b"e"), (tmp_path / "d.txt", b"d")])
    assert not (tmp_path / "e.txt").exists()


def test_a_recipes_spacing_is_recorded_as_the_recipes(tmp_path):
    """[ingest] mm_per_px is said and recorded as from the recipe (was: "user"); the demo's
    as from the sample's truth."""
    body = open({r.name: r for r in list_recipes()}["aorta_to_plan"].file).read()
    assert "mm_per_px = 0.0" in body
    (tmp_path / "r.toml").write_text(body.replace("mm_per_px = 0.0", "mm_per_px = 0.35"))
    png, start, _ = demo_inputs()
    said: list[str] = []
    run_recipe(tmp_path / "r.toml", png, tmp_path / "o", start_px=start, progress=said.append)
    assert any("0.35 mm/px from recipe" in m for m in said)
    assert json.loads((tmp_path / "o" / "path.json").read_text())["mm_per_px_source"] == "recipe"
    side = json.loads((tmp_path / "o" / "plan.json").read_text())
    assert side["inputs"]["mm_per_px_source"] == "recipe"


def test_demo_records_where_its_spacing_came_from(demo):
    res, out, lines = demo
    assert json.loads((out / "path.json").read_text())["mm_per_px_source"] == "sample truth"
    assert not any("from user" in m for m in lines)
    assert not any(m.startswith("wrote") for m in lines)


def test_plan_json_records_the_values_that_won_over_the_recipe(tmp_path):
    """--start, --mm-per-px and --rolled over a recipe's [ingest] start_px / mm_per_px and
    [plan] rolled: plan.json's recipe settings hold the winners (they held the recipe's values,
    which lost), as they did for --roi and --frame."""
    src = {r.name: r for r in list_recipes()}["aorta_to_plan"].file
    body = open(src).read()
    assert "start_px = []" in body and "mm_per_px = 0.0" in body
    body = body.replace("start_px = []", "start_px = [29, 406]").replace(
        "mm_per_px = 0.0", "mm_per_px = 0.5")
    (tmp_path / "mine.toml").write_text(body)
    png = sample_path("carm", "right_wire.png")
    truth = json.loads(sample_path("carm", "right_wire.json").read_text())
    out = tmp_path / "o"
    # (numpy numbers as a caller's may be: the recipe's type check refused np.int64)
    run_recipe(tmp_path / "mine.toml", png, out, start_px=np.array(truth["start_px"]),
               mm_per_px=np.float64(truth["mm_per_px"]), rolled=True,
               roi=np.array([0, 0, 640, 640], np.int64))
    side = json.loads((out / "plan.json").read_text())
    ingest = side["inputs"]["recipe"]["settings"]["ingest"]
    assert ingest["start_px"] == list(map(float, truth["start_px"]))
    assert ingest["mm_per_px"] == truth["mm_per_px"]
    assert side["inputs"]["recipe"]["settings"]["plan"]["rolled"] is True


@pytest.mark.parametrize("text, said", [
    ("", "the recipe is empty"),
    ("\ufeff[walls]\nblur_sigma_px = 1.5\n", "byte-order mark"),
    ("[recipe]\nstages = 5\n", "[recipe]: stages must be a list, got 5"),
    ("[recipe]\nmechanism = 5\n", "[recipe]: mechanism must be text, got 5"),
    ("[recipe]\nname = 5\n", "[recipe]: name must be text"),
    ("[ingest]\nframe = true\n", "[ingest] frame must be a whole number, got True"),
    ('[ingest]\nstart_px = ["29", "406"]\n', "start_px must hold finite numbers"),
    ("[ingest]\nstart_px = [true, false]\n", "start_px must hold finite numbers"),
    ("[ingest]\nroi = [0, 0, 100, nan]\n", "roi must hold finite numbers"),
    ("[walls]\nmax_width_mm = inf\n", "max_width_mm must be finite and > 0 mm, got inf"),
    ("[walls]\nsoft_edge_blur_px = [2.0, inf]\n", "soft_edge_blur_px must hold sigmas > 0"),
    ("[walls]\nrefine_iterations = 1000000000\n", "refine_iterations must be 1-20"),
    ('[recipe]\nmechanism = "nope/mech.toml"\n',
     "[recipe]: mechanism = 'nope/mech.toml': no such file"),
])
def test_a_recipe_s_mistakes_are_refused_with_the_file_and_the_key(tmp_path, text, said):
    """Each was a traceback (inf, strings, true for a frame, a number for the stages), a
    silent run (an empty file at the defaults, [true, false] as (1, 0), 5 as the path '5'),
    a run without end (10^9 refinements), or 'invalid statement' for a BOM."""
    f = tmp_path / "mine.toml"
    f.write_bytes(text.encode("utf-8"))
    with pytest.raises(SettingsError, match=re.escape(said)) as ei:
        load_recipe(f)
    assert "mine.toml" in str(ei.value)


def test_a_settings_file_is_checked_whole(tmp_path):
    """--settings with a recipe whose [plan] key is misspelt is refused (its [walls] was taken
    and the rest never read), and an empty settings file too (it gave the defaults)."""
    f = tmp_path / "s.toml"
    f.write_text("[walls]\nblur_sigma_px = 1.5\n[plan]\nratehz = 5\n")
    with pytest.raises(SettingsError, match=r"ratehz \(did you mean 'rate_hz'\?\)"):
        load_settings_table(f, "walls")
    f.write_text("")
    with pytest.raises(SettingsError, match="the settings file is empty"):
        load_settings_table(f, "walls")
    f.write_text("[walls]\nblur_sigma_px = 2.0\n[plan]\nrate_hz = 5\n")
    assert load_settings_table(f, "walls") == {"blur_sigma_px": 2.0}
    f.write_text("blur_sigma_px = 2.5\n")  # one stage's keys at the top level
    assert load_settings_table(f, "walls") == {"blur_sigma_px": 2.5}
