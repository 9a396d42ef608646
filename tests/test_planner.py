"""Tests of coast_vision.planner: paths, FTL plans, timing under limits, forward kinematics."""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import re

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from coast_vision import __version__, model
from coast_vision.errors import PlanError, SettingsError, StartPointError
from coast_vision.planner import (
    COUNT_COLUMNS,
    CSV_COLUMNS,
    Arc,
    Path,
    PlanSettings,
    Straight,
    file_sha256,
    load_path,
    path_to_pixels,
    plan_ftl,
    simulate_plan,
)

SEED = dict(a_mm=40.0, delta_mm=159.6, theta_deg=40.45, turn="left")


@pytest.fixture(scope="module")
def mech():
    return model.load_mechanism()


@pytest.fixture(scope="module")
def seed_plan(mech):
    return plan_ftl(Path.from_params(**SEED), mech)


def _fd_limits(plan):
    """Independent finite-difference check of every axis: returns the worst ratio to a limit."""
    worst = 0.0
    dt = 1.0 / plan.settings.rate_hz
    for name in ("x_t", "x_b", "x_d"):
        x = plan.axis(name)
        lim = plan.mechanism.limits[name]
        xp = np.concatenate([[x[0]], x, [x[-1]]])
        v = np.abs(np.diff(xp)) / dt
        a = np.abs(np.diff(xp, 2)) / dt**2
        worst = max(worst, v.max() / lim.v_max_mm_per_s, a.max() / lim.a_max_mm_per_s2)
        assert x.min() >= lim.min_mm - 1e-9, name
        assert x.max() <= lim.max_mm + 1e-9, name
    return worst


# ---- paths ---------------------------------------------------------------------------------


def test_seed_path_geometry():
    p = Path.from_params(**SEED)
    arc = p.segments[1]
    assert arc.length_mm == pytest.approx(112.675, abs=1e-3)  # the seed's 112.7 mm of arc
    x, y, h = p.sample(np.array([0.0, 40.0, p.length_mm]))
    th = math.radians(40.45)
    assert x[-1] == pytest.approx(40 + 159.6 * math.sin(th), abs=1e-9)
    assert y[-1] == pytest.approx(159.6 * (1 - math.cos(th)), abs=1e-9)
    assert math.degrees(h[-1]) == pytest.approx(40.45, abs=1e-9)
    assert (x[1], y[1]) == pytest.approx((40.0, 0.0))


def test_right_turn_mirrors_left():
    left = Path.from_params(10, 50, 60, "left")
    right = Path.from_params(10, 50, 60, "right")
    s = np.linspace(0, left.length_mm, 9)
    xl, yl, hl = left.sample(s)
    xr, yr, hr = right.sample(s)
    np.testing.assert_allclose(xl, xr, atol=1e-12)
    np.testing.assert_allclose(yl, -yr, atol=1e-12)
    np.testing.assert_allclose(hl, -hr, atol=1e-12)


def test_nearest_point_known_answers():
    p = Path.from_params(40, 100, 90, "left")  # arc centre at (40, 100)
    d, s, h = p.nearest(np.array([20.0, 40.0, 40.0]), np.array([3.0, 50.0, 100.0]))
    assert d[0] == pytest.approx(3.0)  # above the straight
    assert s[0] == pytest.approx(20.0)
    assert d[1] == pytest.approx(50.0)  # inside the arc, 50 mm from the circle at angle 0..90
    assert d[2] == pytest.approx(100.0)  # the centre itself
    # a point on the arc at 45 deg, pushed 2 mm outward
    ang = math.radians(45)
    px, py = 40 + 102 * math.sin(ang), 100 - 102 * math.cos(ang)
    d, s, h = p.nearest(np.array([px]), np.array([py]))
    assert d[0] == pytest.approx(2.0, abs=1e-9)
    assert s[0] == pytest.approx(40 + 100 * ang, abs=1e-9)
    assert math.degrees(h[0]) == pytest.approx(45.0, abs=1e-9)


def test_path_files_toml_json_and_walls_json(tmp_path):
    toml = tmp_path / "p.toml"
    toml.write_text(
        '[[segment]]\ntype = "straight"\nlength_mm = 20\n'
        '[[segment]]\ntype = "arc"\nradius_mm = 80\nangle_deg = 30\nturn = "left"\n'
        '[[segment]]\ntype = "straight"\nlength_mm = 15\n'
    )
    p = load_path(toml)
    assert [s.kind for s in p.segments] == ["straight", "arc", "straight"]
    assert p.length_mm == pytest.approx(35 + 80 * math.radians(30))
    js = tmp_path / "p.json"
    js.write_text(json.dumps(p.to_dict()))
    q = load_path(js)
    assert q.segments == p.segments
    w = tmp_path / "path.json"  # what coast walls --json writes
    w.write_text(
        json.dumps(
            {"a_mm": 40, "delta_mm": 159.6, "theta_deg": 40.45, "turn": "left", "a_std_mm": 0.1}
        )
    )
    with pytest.raises(SettingsError, match="no such path file"):
        load_path(tmp_path / "missing.json")
    r = load_path(w)
    assert r.segments == Path.from_params(**SEED).segments


@pytest.mark.parametrize("data, says", [
    (dict(SEED, theta_rad=0.7), r"unknown key\(s\) theta_rad \(did you mean 'theta_deg'\?\)"),
    (dict(SEED, Turn="right"), r"unknown key\(s\) Turn \(did you mean 'turn'\?\)"),
    ({"segments": [{"type": "straight", "length_mm": 5}], "segmnts": []},
     r"unknown key\(s\) segmnts \(did you mean 'segments'\?\)"),
    ({"segments": [{"type": "straight", "length_mm": 5}], **SEED},
     r"unknown key\(s\) a_mm, delta_mm, theta_deg, turn; a path file gives either segments "
     r"\(TOML: \[\[segment\]\] tables\) or a_mm, delta_mm, theta_deg and turn .*not both$"),
])
def test_path_file_unknown_top_level_keys_are_refused(tmp_path, data, says):
    """A typo beside a_mm/delta_mm/theta_deg/turn (theta_rad) was ignored, the path planned
    without it; a segments list beside a_mm..turn silently won."""
    f = tmp_path / "p.json"
    f.write_text(json.dumps(data))
    with pytest.raises(SettingsError, match=rf"{re.escape(str(f))}: {says}"):
        load_path(f)
    with pytest.raises(SettingsError, match=says):
        Path.from_mapping(data)


def test_the_path_files_coast_writes_still_load(tmp_path):
    """Every key of what coast walls --json and coast run's path.json carry is accepted (not
    read: the same path as a_mm..turn alone), as is a plan sidecar's "path" (Path.to_dict)."""
    from click.testing import CliRunner

    from coast_vision.cli.main import cli
    from coast_vision.pipeline import demo_inputs

    png, start, mm = demo_inputs()
    common = [str(png), "--start", f"{start[0]},{start[1]}", "--mm-per-px", str(mm)]
    r = CliRunner().invoke(cli, ["walls", *common, "--json"], catch_exceptions=False)
    assert r.exit_code == 0, r.output
    (tmp_path / "walls.json").write_text(r.stdout)
    r = CliRunner().invoke(cli, ["run", "aorta_to_plan", *common, "--out", str(tmp_path / "o")],
                           catch_exceptions=False)
    assert r.exit_code == 0, r.output
    for f in (tmp_path / "walls.json", tmp_path / "o" / "path.json"):
        d = json.loads(f.read_text())
        assert {"walls", "start_px", "mm_per_px_source", "frame"} <= set(d), f
        expect = Path.from_params(d["a_mm"], d["delta_mm"], d["theta_deg"], d["turn"])
        assert load_path(f).segments == expect.segments
    side = json.loads((tmp_path / "o" / "plan.json").read_text())
    assert set(side["path"]) == {"segments", "length_mm", "frame", "source"}
    assert Path.from_mapping(side["path"]).segments == load_path(f).segments


def test_coast_run_s_path_json_gives_back_the_path_it_planned(tmp_path):
    """A recipe whose [path] adds a 15 mm exit straight: `coast plan --path run/path.json`
    plans what `coast run` planned (the file's a, delta and theta alone left the exit out)."""
    from pathlib import Path as Path_

    from click.testing import CliRunner

    from coast_vision.cli.main import cli
    from coast_vision.pipeline import demo_inputs, list_recipes

    png, start, mm = demo_inputs()
    info = next(i for i in list_recipes() if i.name == "aorta_to_plan")
    text = Path_(info.file).read_text()
    assert "exit_straight_mm = 0.0" in text
    recipe = tmp_path / "exit.toml"
    recipe.write_text(text.replace("exit_straight_mm = 0.0", "exit_straight_mm = 15.0"))
    r = CliRunner().invoke(cli, ["run", str(recipe), str(png), "--start", f"{start[0]},{start[1]}",
                                 "--mm-per-px", str(mm), "--out", str(tmp_path / "o")],
                           catch_exceptions=False)
    assert r.exit_code == 0, r.output
    p = load_path(tmp_path / "o" / "path.json")
    assert p.segments[-1] == Straight(15.0) and len(p.segments) == 3
    planned = json.loads((tmp_path / "o" / "plan.json").read_text())["path"]
    assert p.segments == Path.from_mapping(planned).segments


def test_path_file_errors(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(
        '[[segment]]\ntype = "arc"\nradius_mm = 80\nangle_deg = 30\nturn = "left"\nradus = 3\n'
    )
    with pytest.raises(SettingsError, match="radus"):
        load_path(bad)
    bad.write_text('[[segment]]\ntype = "spiral"\nlength_mm = 3\n')
    with pytest.raises(SettingsError, match="spiral"):
        load_path(bad)
    bad.write_text('[[segment]]\ntype = "arc"\nradius_mm = -5\nangle_deg = 30\nturn = "left"\n')
    with pytest.raises(PlanError, match="radius_mm > 0"):
        load_path(bad)
    bad.write_text(
        '[[segment]]\ntype = "arc"\nradius_mm = 80\nangle_deg = 30\nturn = "left"\nlength_mm = 50\n'
    )
    with pytest.raises(SettingsError, match="radius_mm \\* angle = 41.8879"):
        load_path(bad)


@pytest.mark.parametrize("form", ["json", "toml"])
@pytest.mark.parametrize("key", ["a_mm", "delta_mm", "theta_deg"])
@pytest.mark.parametrize("value", ["nan", "inf", "-inf"])
def test_path_file_non_finite_values_are_refused(tmp_path, form, key, value):
    """A NaN a_mm planned the arc alone (the straight silently dropped); every non-finite
    number in a path file is refused, naming the key and the file."""
    d = dict(SEED)
    if form == "json":
        f = tmp_path / "p.json"
        d[key] = float(value)
        f.write_text(json.dumps(d))  # NaN / Infinity, as Python's json writes them
    else:
        f = tmp_path / "p.toml"
        f.write_text("".join(f"{k} = {value if k == key else json.dumps(v)}\n"
                             for k, v in d.items()))
    with pytest.raises(SettingsError, match=rf"{re.escape(str(f))}: {key} must be a finite "
                                            rf"number, got {value}$"):
        load_path(f)


@pytest.mark.parametrize("seg, key", [
    ('type = "straight"\nlength_mm = nan', "length_mm"),
    ('type = "straight"\nlength_mm = inf', "length_mm"),
    ('type = "arc"\nradius_mm = inf\nangle_deg = 30\nturn = "left"', "radius_mm"),
    ('type = "arc"\nradius_mm = 80\nangle_deg = nan\nturn = "left"', "angle_deg"),
    ('type = "arc"\nradius_mm = 80\nangle_deg = 30\nturn = "left"\nlength_mm = nan',
     "length_mm"),
])
def test_path_file_segments_refuse_non_finite_values(tmp_path, seg, key):
    f = tmp_path / "p.toml"
    f.write_text('[[segment]]\ntype = "straight"\nlength_mm = 10\n[[segment]]\n' + seg + "\n")
    with pytest.raises(SettingsError, match=rf"segment 2 \(\w+\): {key} must be a finite number"):
        load_path(f)


def test_a_nan_straight_is_refused_not_dropped():
    with pytest.raises(PlanError, match="a .straight length. must be a finite number >= 0 mm"):
        Path.from_params(float("nan"), 100, 30, "left")


@pytest.mark.parametrize("args, says", [
    ((40, float("nan"), 30, "left"), r"delta_mm: delta \(arc radius\) must be a finite number > 0 "
                                     r"mm, got nan"),
    ((40, 100, float("inf"), "left"), r"theta_deg: theta \(arc angle\) must be a finite number "
                                      r"in \(0, 360\) deg, got inf"),
    (("40", 100, 30, "left"), r"a_mm: a \(straight length\) must be a finite number >= 0 mm, "
                              r"got '40'"),
    ((40, None, 30, "left"), r"delta_mm: .* got None"),
    ((True, 100, 30, "left"), r"a_mm: .* got True"),
    ((40, 100, 30, "up"), r"turn must be 'left' or 'right', got 'up'"),
])
def test_from_params_refuses_non_numbers_naming_the_argument(args, says):
    """A NaN radius was refused as the arc's radius_mm, not the delta_mm given; a text or None
    was a TypeError."""
    with pytest.raises(PlanError, match=says):
        Path.from_params(*args)


@pytest.mark.parametrize("make, says", [
    (lambda: Straight("5"), r"a straight segment needs length_mm >= 0 \(a finite number\), "
                            r"got '5'"),
    (lambda: Straight(float("-inf")), r"needs length_mm >= 0 \(a finite number\), got -inf"),
    (lambda: Arc(None, 30, "left"), r"an arc needs radius_mm > 0 \(a finite number\), got None"),
    (lambda: Arc(50, "30", "left"), r"an arc needs 0 < angle_deg < 360 \(a finite number\), "
                                    r"got '30'"),
    (lambda: Arc(float("nan"), 30, "left"), r"radius_mm > 0 \(a finite number\), got nan"),
])
def test_segments_refuse_non_numbers(make, says):
    with pytest.raises(PlanError, match=says):
        make()


@pytest.mark.parametrize("value, says", [
    ("forty", "'forty'"), ("true", "True"), ("[1]", r"\[1\]"), ("null", "None")])
def test_path_file_text_or_other_non_numbers_are_refused(tmp_path, value, says):
    """A text number crashed with a ValueError; now it is refused naming key and file."""
    f = tmp_path / "p.json"
    f.write_text('{"a_mm": ' + (json.dumps(value) if value == "forty" else value)
                 + ', "delta_mm": 100, "theta_deg": 30, "turn": "left"}')
    with pytest.raises(SettingsError, match=rf"p\.json: a_mm must be a finite number, got {says}"):
        load_path(f)
    f.write_text('{"segments": [{"type": "straight", "length_mm": "forty"}]}')
    with pytest.raises(SettingsError, match=r"segment 1 \(straight\): length_mm must be a finite "
                                            r"number, got 'forty'"):
        load_path(f)
    f.write_text('{"a_mm": " 40 ", "delta_mm": 100, "theta_deg": 30, "turn": "left"}')
    assert load_path(f).length_mm == pytest.approx(40 + 100 * math.radians(30))  # as before


@pytest.mark.parametrize("name", ["frame.dcm", "p.json", "p.toml"])
def test_path_file_that_is_not_text_is_refused(tmp_path, name):
    f = tmp_path / name
    f.write_bytes(b"\x00\x9e\xffDICM" + bytes(np.random.default_rng(3).integers(0, 256, 200,
                                                                               dtype=np.uint8)))
    with pytest.raises(SettingsError, match=rf"{name}: not a text file .UTF-8.; a path file is"):
        load_path(f)


def test_path_to_pixels_y_down():
    # travelling right on screen, a left turn goes up on screen (smaller y)
    p = Path.from_params(10, 50, 90, "left")
    x, y, _ = p.sample(np.array([p.length_mm]))
    px = path_to_pixels(x, y, start_px=(100, 200), direction=(1, 0), mm_per_px=0.5)
    assert px[0, 0] == pytest.approx(100 + (10 + 50) / 0.5)
    assert px[0, 1] == pytest.approx(200 - 50 / 0.5)
    # any nonzero length of direction is the same direction
    px2 = path_to_pixels(x, y, start_px=(100, 200), direction=(7, 0), mm_per_px=0.5)
    np.testing.assert_allclose(px2, px)


@pytest.mark.parametrize("kw, error, says", [
    (dict(direction=(0, 0)), SettingsError, r"direction must be a nonzero \(dx, dy\)"),
    (dict(direction=(float("nan"), 1)), SettingsError, "direction must be two finite numbers"),
    (dict(direction=(1, 0, 0)), SettingsError, "direction must be two finite numbers"),
    (dict(mm_per_px=0), SettingsError, "mm_per_px must be a finite number > 0, got 0"),
    (dict(mm_per_px=-0.5), SettingsError, "mm_per_px must be a finite number > 0, got -0.5"),
    (dict(mm_per_px=float("inf")), SettingsError, "mm_per_px must be a finite number > 0"),
    (dict(start_px=(float("nan"), 3)), StartPointError, "start_px must be two finite numbers"),
    (dict(start_px="here"), StartPointError, "start_px must be two finite numbers"),
    (dict(y=[0.0, 1.0]), SettingsError, r"one shape, got \(3,\) and \(2,\)"),
    (dict(y=[0.0, float("nan"), 1.0]), SettingsError, r"point 1 \(of 3\) is \(1.0, nan\)"),
])
def test_path_to_pixels_refuses_what_gives_no_pixels(kw, error, says):
    """direction (0, 0) and a NaN start gave NaN pixels, mm_per_px = 0 inf, a negative
    mm_per_px mirrored the path, x and y of two lengths a raw numpy error."""
    args = dict(x=[0.0, 1.0, 2.0], y=[0.0, 0.0, 1.0], start_px=(10, 20), direction=(1, 0),
                mm_per_px=0.5) | kw
    with pytest.raises(error, match=says):
        path_to_pixels(args.pop("x"), args.pop("y"), **args)


# ---- the seed's path -----------------------------------------------------------------------


def test_seed_plan_arc_rows_follow_the_model(seed_plan, mech):
    p = seed_plan
    k = 1000.0 / 159.6
    arc = (p.phase == "arc") & (p.x_b_mm < 75.0)
    assert arc.sum() > 50
    expect = model.tendon_stroke(k, p.x_b_mm[arc], p.x_d_mm[arc], mech.params)
    assert np.max(np.abs(p.x_t_mm[arc] - expect)) <= 1e-6
    # X_b grows with the arc length advanced
    np.testing.assert_allclose(p.x_b_mm[arc], p.x_d_mm[arc] - 40.0, atol=1e-9)
    np.testing.assert_allclose(p.kappa_target_per_m[arc], k)
    # straights: X_b = 0 and the tendon slack
    st_ = p.phase == "straight"
    assert np.all(p.x_b_mm[st_] == 0) and np.all(p.x_t_mm[st_] == 0)
    # beyond 75 mm of arc: X_b held at the limit, the curvature target kept
    hold = p.phase == "arc_hold"
    assert hold.any() and np.all(p.x_b_mm[hold] == 75.0)
    expect = model.tendon_stroke(k, 75.0, p.x_d_mm[hold], mech.params)
    assert np.max(np.abs(p.x_t_mm[hold] - expect)) <= 1e-6
    # the path from {a, delta, theta} ends where the arc ends
    assert p.x_d_mm[-1] == pytest.approx(40 + 159.6 * math.radians(40.45), abs=1e-9)


def test_seed_plan_meta_states_strategy_and_predictions(seed_plan):
    meta = seed_plan.meta
    assert meta["strategy"]["name"] == "hold"
    assert meta["strategy"]["arcs_beyond_limit"][0]["beyond_mm"] == pytest.approx(37.675, abs=1e-3)
    free, conf = meta["predicted"]["free"], meta["predicted"]["conforming"]
    assert conf["max_deviation_mm"] < 0.1
    # free space: the rigid part pushes along the insertion axis; the tip leaves the path
    assert free["per_phase"]["arc"]["max_deviation_mm"] < 0.1
    assert free["per_phase"]["arc_hold"]["max_deviation_mm"] > 5.0
    sim = simulate_plan(seed_plan, body="free")
    assert free["max_deviation_mm"] == pytest.approx(sim.max_deviation_mm)
    # the analytic free-space end point: straight X_d - X_b along x, then a 75 mm arc
    R, L = 159.6, 75.0
    lr = 40 + R * math.radians(40.45) - L
    assert sim.tip_x_mm[-1] == pytest.approx(lr + R * math.sin(L / R), abs=1e-3)
    assert sim.tip_y_mm[-1] == pytest.approx(R * (1 - math.cos(L / R)), abs=1e-3)


def test_seed_plan_respects_limits_and_time(seed_plan):
    assert _fd_limits(seed_plan) <= 1.0 + 1e-9
    dt = np.diff(seed_plan.t_s)
    assert np.all(dt > 0)
    np.testing.assert_allclose(dt, 1 / 20.0)
    assert seed_plan.t_s[0] == 0.0


# ---- figures of issue point 4 ----------------------------------------------------------------


@pytest.mark.parametrize("a, delta, theta", [(30, 80, 50), (0, 60, 70), (60, 300, 14)])
def test_free_space_follows_straight_plus_short_arc(mech, a, delta, theta):
    path = Path.from_params(a, delta, theta, "left")
    assert path.arcs[0].length_mm <= 75
    plan = plan_ftl(path, mech)
    sim = simulate_plan(plan, body="free")
    assert sim.max_deviation_mm < 0.1
    assert sim.max_heading_error_deg < 0.1
    assert _fd_limits(plan) <= 1 + 1e-9


def test_conforming_follows_several_bends(mech):
    path = Path(
        (
            Straight(20),
            Arc(100, 30, "left"),
            Straight(30),
            Arc(60, 60, "left"),
            Straight(10),
            Arc(200, 20, "left"),
        )
    )
    plan = plan_ftl(path, mech, rate_hz=25)
    conf = simulate_plan(plan, body="conforming")
    assert conf.max_deviation_mm < 0.1
    free = simulate_plan(plan, body="free")
    assert free.max_deviation_mm > 1.0  # free space cannot follow a second bend
    phases = list(dict.fromkeys(plan.phase))
    assert phases == ["straight", "tension", "arc", "straighten", "release"]
    assert _fd_limits(plan) <= 1 + 1e-9
    # after each arc the tip straightens: X_b back to 0 before the next straight
    assert np.all(plan.x_b_mm[plan.phase == "straight"] == 0)


def test_model_and_plan_checked_against_each_other(mech):
    plan = plan_ftl(Path.from_params(30, 80, 50, "left"), mech)
    other = mech.params.replace(mu_inn=0.40)  # a wire with more friction than planned for
    sim = simulate_plan(plan, other, body="free")
    assert sim.max_deviation_mm > 0.5
    assert simulate_plan(plan, body="free").max_deviation_mm < 0.1


def test_track_free_keeps_the_free_space_tip_on_the_centreline(mech):
    plan = plan_ftl(Path.from_params(**SEED), mech, strategy="track_free")
    free = simulate_plan(plan, body="free")
    assert free.max_deviation_mm < 0.1
    tr = plan.phase == "arc_track"
    assert tr.any() and np.all(plan.x_b_mm[tr] == 75.0)
    # rows still follow the model, at each row's own curvature target (above 1/delta)
    expect = model.tendon_stroke(plan.kappa_target_per_m[tr], 75.0, plan.x_d_mm[tr], mech.params)
    assert np.max(np.abs(plan.x_t_mm[tr] - expect)) <= 1e-6
    assert np.all(plan.kappa_target_per_m[tr] >= 1000 / 159.6 - 1e-9)
    # known answer at the end: (1 - cos(75 k)) / k = R (1 - cos theta) for the tip's lateral offset
    k = plan.kappa_target_per_m[-1] / 1000
    R, th = 159.6, math.radians(40.45)
    assert (1 - math.cos(75 * k)) / k == pytest.approx(R * (1 - math.cos(th)), abs=1e-6)
    assert free.heading_error_deg[-1] == pytest.approx(math.degrees(75 * k - th), abs=1e-6)
    assert plan.meta["predicted"]["conforming"]["max_deviation_mm"] > 5.0
    assert _fd_limits(plan) <= 1 + 1e-9


def test_track_free_limits(mech):
    reach = 75 * (1 - math.cos(2.3311223704144226)) / 2.3311223704144226  # 54.3 mm
    with pytest.raises(PlanError, match=f"reaches at most {reach:.1f} mm sideways"):
        plan_ftl(Path.from_params(10, 100, 100, "left"), mech, strategy="track_free")
    two = Path((Straight(10), Arc(100, 20, "left"), Arc(100, 60, "left")))
    with pytest.raises(PlanError, match="first arc and its last segment"):
        plan_ftl(two, mech, strategy="track_free")


# ---- errors ----------------------------------------------------------------------------------


def test_wrong_turn_asks_to_roll_and_rolled_plans(mech):
    path = Path.from_params(20, 80, 40, "right")
    with pytest.raises(PlanError, match=r"roll the wire 180 deg.*--rolled"):
        plan_ftl(path, mech)
    plan = plan_ftl(path, mech, rolled=True)
    assert simulate_plan(plan, body="free").max_deviation_mm < 0.1
    both = Path((Arc(80, 20, "left"), Arc(80, 20, "right")))
    with pytest.raises(PlanError, match="both left and right"):
        plan_ftl(both, mech)


def test_strategy_error_rejects_long_arc(mech):
    with pytest.raises(
        PlanError, match=r"x_b would go above its max 75 mm.*reach 112\.7 mm.*37\.7 mm beyond"
    ):
        plan_ftl(Path.from_params(**SEED), mech, strategy="error")


def test_x_t_range_error_names_axis_place_and_amount(mech):
    lim = dict(mech.limits)
    lim["x_t"] = dataclasses.replace(lim["x_t"], max_mm=0.6)
    tight = dataclasses.replace(mech, limits=lim)
    path = Path.from_params(10, 60, 60, "left")
    with pytest.raises(PlanError) as err:
        plan_ftl(path, tight)
    msg = str(err.value)
    assert msg.startswith("x_t would go above its max 0.6 mm")
    m = re.search(
        r"first at path arc length ([\d.]+) mm \(t = ([\d.]+) s.*by up to ([\d.]+) mm", msg
    )
    assert m, msg
    assert float(m.group(1)) == pytest.approx(10.0, abs=0.05)  # the tension at the arc's start
    # by how much: the largest stroke the model needs over this arc, minus the limit
    xb = np.linspace(0, path.arcs[0].length_mm, 2001)
    need = model.tendon_stroke(1000 / 60, xb, 10 + xb, mech.params)
    assert float(m.group(3)) == pytest.approx(need.max() - 0.6, abs=2e-3)
    assert "not clipped" in msg


def test_x_d_range_error(mech):
    with pytest.raises(PlanError, match=r"x_d would go above its max 1500 mm.*by up to 2\.6"):
        plan_ftl(Path.from_params(**SEED), mech, x_d_start_mm=1350.0)


@pytest.mark.parametrize("path, phase, end", [
    (Path.from_params(1e12, 100, 10, "left"), "segment 1, phase straight", 1e12 + 17.453),
    (Path.from_params(40, 1e10, 10, "left"), "segment 2, phase arc_hold",
     40 + 1e10 * math.radians(10)),
    (Path.from_params(40, 1e9, 40.45, "left"), "segment 2, phase arc_hold",  # was OOM at 23 GB
     40 + 1e9 * math.radians(40.45)),
    (Path((Straight(1000), Arc(100, 30, "left"), Straight(1e9))), "segment 3, phase straight",
     1e9 + 1000 + 52.360),
])
def test_a_path_longer_than_x_d_travel_is_refused_before_any_row_is_made(mech, monkeypatch, path,
                                                                         phase, end):
    """A kilometre of path ran out of memory making its rows (30 GiB for --a 1e9); the x_d
    travel is checked before any row is sampled, with the axis, where and by how much."""
    def no_rows(*a, **k):
        raise AssertionError("rows were sampled")

    monkeypatch.setattr("coast_vision.planner._time_moves", no_rows)
    with pytest.raises(PlanError) as err:
        plan_ftl(path, mech)
    msg = str(err.value)
    assert msg.startswith(f"x_d would go above its max 1500 mm: first at path arc length 1500.0 "
                          f"mm ({phase}), by up to ")
    m = re.search(r"by up to ([\d.e+]+) mm \(at the path's end, arc length ([\d.e+]+) mm\)", msg)
    assert m, msg
    assert float(m.group(2)) == pytest.approx(end, rel=1e-3)
    assert float(m.group(1)) == pytest.approx(end - 1500, rel=1e-3)
    assert "shorten it or lower x_d_start_mm" in msg and "not clipped" in msg


def test_x_d_travel_check_of_a_free_space_tracked_arc(mech):
    """Under 'track_free' X_d is not the path's arc length (the bending segment curls more than
    the arc, so more wire goes out: 158.6 mm for 152.7 mm of path): the check uses the x_d the
    plan would reach, and finds where it passes its max (known answer: the rows of the same
    plan started at 0)."""
    free = plan_ftl(Path.from_params(**SEED), mech, strategy="track_free")
    end = float(free.x_d_mm[-1])
    assert end > Path.from_params(**SEED).length_mm + 5.0
    start = 1500.0 - end + 1.0
    with pytest.raises(PlanError) as err:
        plan_ftl(Path.from_params(**SEED), mech, strategy="track_free", x_d_start_mm=start)
    msg = str(err.value)
    m = re.search(r"first at path arc length ([\d.]+) mm \(segment 2, phase arc_track\), by up "
                  r"to ([\d.]+) mm", msg)
    assert m, msg
    assert float(m.group(2)) == pytest.approx(1.0, abs=1e-3)
    s_cross = np.interp(end - 1.0, free.x_d_mm, free.s_target_mm)
    assert float(m.group(1)) == pytest.approx(s_cross, abs=0.05)
    # 1.01 mm less start and it plans
    plan_ftl(Path.from_params(**SEED), mech, strategy="track_free", x_d_start_mm=start - 1.01)


@pytest.mark.parametrize("start, min_mm, says", [
    (-100.0, 0.0, r"x_d_start_mm = -100 mm is below x_d's min 0 mm \(\[limits.x_d\] min_mm\); .*"
                  r"use x_d_start_mm >= 0$"),
    (5.0, 10.0, r"x_d_start_mm = 5 mm is below x_d's min 10 mm \(\[limits.x_d\] min_mm\)"),
    (-1.0, -50.0, r"x_d_start_mm = -1 mm is below x_d's min 0 mm \(the model: X_d starts at 0\)"),
])
def test_x_d_start_below_the_x_d_range_names_the_setting(mech, start, min_mm, says):
    """x_d_start_mm = -100 said "advancement x_d_mm = -60 is negative" (the model's words at
    the arc's start), naming no setting; a start below [limits.x_d] min_mm was found after the
    rows were made, with the advice to "shorten it or lower x_d_start_mm"."""
    m = _with_limits(mech, "x_d", min_mm=min_mm)
    with pytest.raises(PlanError, match=says):
        plan_ftl(Path.from_params(**SEED), m, x_d_start_mm=start)
    plan_ftl(Path.from_params(**SEED), m, x_d_start_mm=max(min_mm, 0.0))  # the value said plans


def test_an_arc_past_the_notch_hard_stop_says_the_smallest_radius(mech):
    """A radius of 0.001 mm said only "past the notch hard stop 1236 1/m"."""
    kmax = model.section_properties(mech.params).kappa_max_per_m
    with pytest.raises(PlanError) as err:
        plan_ftl(Path.from_params(40, 0.001, 40.45, "left"), mech)
    msg = str(err.value)
    m = re.fullmatch(r"segment 2 \(arc\) has radius 0\.001 mm, a curvature of 1e\+06 1/m past "
                     r"the notch hard stop 1236 1/m: the wire bends to a radius of no less than "
                     r"([\d.]+) mm \(1/kappa_max\); use a path whose arcs have a larger radius",
                     msg)
    assert m, msg
    r_min = float(m.group(1))
    assert r_min == pytest.approx(1000 / kmax, abs=0.01) and r_min >= 1000 / kmax
    with pytest.raises(PlanError, match="x_t would go above"):  # at r_min: the stroke limit
        plan_ftl(Path.from_params(40, r_min, 40.45, "left"), mech)


def _with_limits(mech, axis, **changes):
    lim = dict(mech.limits)
    lim[axis] = dataclasses.replace(lim[axis], **changes)
    return dataclasses.replace(mech, limits=lim)


def test_a_max_step_too_small_to_sample_is_refused_with_one_that_fits(mech):
    """max_step_mm = 1e-6 (inside (0, 10]) sampled the seed's moves at 1.1e8 points: a
    MemoryError after 16 s. Refused before sampling, with a step that does fit."""
    with pytest.raises(SettingsError) as err:
        plan_ftl(Path.from_params(**SEED), mech, max_step_mm=1e-6)
    msg = str(err.value)
    m = re.fullmatch(r"max_step_mm = 1e-06 would time the plan's moves \(114\.7 mm of progress\) "
                     r"at 1\.15e\+08 points, more than the 2,000,000 that fit; use max_step_mm >= "
                     r"([\d.e-]+) \(the default 0\.25 .*\)", msg)
    assert m, msg
    fits = float(m.group(1))
    assert 5e-5 < fits < 1e-4
    ref = plan_ftl(Path.from_params(**SEED), mech)
    plan = plan_ftl(Path.from_params(**SEED), mech, max_step_mm=fits)
    assert plan.n == ref.n  # the suggested step plans, to the same timing


def test_a_path_too_long_to_time_is_refused_before_sampling(mech):
    """An arc of radius 1e9 mm on a mechanism that dispenses that much wire: no step up to
    10 mm times it (it ran out of memory)."""
    big = _with_limits(mech, "x_d", max_mm=1e12)
    says = (r"max_step_mm = 0\.25 would time the plan's moves \(705985684\.4 mm of progress\) at "
            r"2\.82e\+09 points.*even max_step_mm = 10 would not do: the path is too long to plan; "
            r"shorten it")
    with pytest.raises(SettingsError, match=says):
        plan_ftl(Path.from_params(40, 1e9, 40.45, "left"), big)


def test_a_plan_of_too_many_rows_is_refused_with_a_rate_that_fits(mech, monkeypatch):
    """The rows are counted before they are made; the message names rate_hz and a rate at
    which the plan fits (known answer: the seed plan, 684 rows at 20 Hz, under a bound of 1000
    rows)."""
    monkeypatch.setattr("coast_vision.planner.MAX_PLAN_ROWS", 1000)
    with pytest.raises(SettingsError) as err:
        plan_ftl(Path.from_params(**SEED), mech, rate_hz=50)
    msg = str(err.value)
    m = re.fullmatch(r"the plan would have (\d+) rows \(([\d.]+) s at rate_hz = 50 Hz\), more "
                     r"than the 1,000 a plan may have; lower rate_hz to ([\d.]+) Hz or less \(the "
                     r"default is 20 Hz\)", msg)
    assert m, msg
    assert 1000 < int(m.group(1)) == pytest.approx(684 * 50 / 20, rel=0.01)
    assert float(m.group(2)) == pytest.approx(34.1, abs=0.1)
    rate = float(m.group(3))
    assert 25 < rate <= 29
    assert plan_ftl(Path.from_params(**SEED), mech, rate_hz=rate).n <= 1000


def test_a_plan_too_slow_for_any_rate_names_the_mechanism_limits(mech):
    """An x_d speed limit of 1e-6 mm/s made 3e9 rows of the seed's path (out of memory)."""
    slow = _with_limits(mech, "x_d", v_max_mm_per_s=1e-6)
    with pytest.raises(SettingsError, match=r"the plan would have 3\.116e\+09 rows .* more than "
                                            r"the 5,000,000 a plan may have; check the "
                                            r"v_max_mm_per_s and a_max_mm_per_s2 of \[limits\]"):
        plan_ftl(Path.from_params(**SEED), slow)


def test_bad_settings():
    with pytest.raises(SettingsError, match="strategy"):
        PlanSettings(strategy="clip")
    with pytest.raises(SettingsError, match="rate_hz"):
        PlanSettings(rate_hz=0)


# ---- export ----------------------------------------------------------------------------------


def test_csv_and_sidecar(tmp_path, seed_plan):
    out = tmp_path / "plan.csv"
    seed_plan.to_csv(out, counts=True)
    with out.open() as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == list(CSV_COLUMNS) + list(COUNT_COLUMNS)
    assert len(rows) - 1 == seed_plan.n
    t = np.array([float(r[0]) for r in rows[1:]])
    assert np.all(np.diff(t) > 0)
    xd = np.array([float(r[3]) for r in rows[1:]])
    np.testing.assert_allclose(xd, seed_plan.x_d_mm, atol=1e-6)
    cpm = seed_plan.mechanism.transmission["x_d"].counts_per_mm
    assert int(rows[-1][8]) == round(seed_plan.x_d_mm[-1] * cpm)
    # plain CSV: exactly the six columns
    seed_plan.to_csv(tmp_path / "p2.csv")
    assert (tmp_path / "p2.csv").read_text().splitlines()[0] == ",".join(CSV_COLUMNS)
    src = tmp_path / "input.png"
    src.write_bytes(b"frame bytes")
    side = tmp_path / "plan.json"
    seed_plan.to_json(
        side, inputs={"frame": {"file": str(src), "sha256": file_sha256(src)}}, csv_file=out
    )
    meta = json.loads(side.read_text())
    assert meta["software"]["version"] == __version__
    assert meta["inputs"]["frame"]["sha256"] == file_sha256(src)
    assert meta["csv"]["sha256"] == file_sha256(out)
    assert meta["model_params"]["eta"] == pytest.approx(1.0065)
    assert meta["limits"]["x_b"]["max_mm"] == 75.0
    assert meta["strategy"]["name"] == "hold"
    assert set(meta["predicted"]) == {"free", "conforming"}
    assert meta["path"]["segments"][1]["radius_mm"] == 159.6


# ---- property test ----------------------------------------------------------------------------

segment_st = st.one_of(
    st.builds(Straight, st.floats(0.0, 80.0)),
    st.builds(Arc, st.floats(12.0, 400.0), st.floats(3.0, 120.0), st.just("left")),
)


@settings(
    max_examples=30,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow],
)
@given(
    segs=st.lists(segment_st, min_size=1, max_size=4),
    rate=st.sampled_from([10.0, 20.0, 50.0]),
    xd0=st.floats(0.0, 400.0),
    xt_max=st.sampled_from([1.0, 5.0]),
    strategy=st.sampled_from(["hold", "hold", "track_free"]),
)
def test_property_every_plan_respects_every_limit_or_raises(segs, rate, xd0, xt_max, strategy):
    mech = model.load_mechanism()
    lim = dict(mech.limits)
    lim["x_t"] = dataclasses.replace(lim["x_t"], max_mm=xt_max)
    mech = dataclasses.replace(mech, limits=lim)
    try:
        path = Path(tuple(segs))
    except PlanError:
        return  # zero-length path
    try:
        plan = plan_ftl(path, mech, rate_hz=rate, x_d_start_mm=xd0, strategy=strategy)
    except PlanError as exc:
        msg = str(exc)
        assert re.match(
            r"(x_t|x_b|x_d) would go|curvature .* past the notch hard stop|strategy 'track_free'",
            msg,
        ), msg
        if msg.startswith("x_t would go above") and strategy == "hold":
            # justified: some arc needs more stroke than the limit allows
            need = 0.0
            xd = xd0
            for s in segs:
                if isinstance(s, Arc):
                    xb = np.linspace(0, min(s.length_mm, 75.0), 400)
                    need = max(
                        need,
                        float(np.max(model.tendon_stroke(s.kappa_per_m, xb, xd + xb, mech.params))),
                    )
                xd += s.length_mm
            assert need > xt_max - 1e-6
        return
    assert _fd_limits(plan) <= 1 + 1e-9
    assert np.all(np.diff(plan.t_s) > 0)
    # never clipped: every arc row is exactly the model's stroke for its target curvature
    m = np.isin(plan.phase, ["arc", "arc_hold", "arc_track"])
    if m.any():
        expect = model.tendon_stroke(
            plan.kappa_target_per_m[m], plan.x_b_mm[m], plan.x_d_mm[m], mech.params
        )
        assert np.max(np.abs(plan.x_t_mm[m] - expect)) <= 1e-6
    if strategy == "hold":
        assert plan.x_d_mm[-1] == pytest.approx(xd0 + path.length_mm, abs=1e-9)
    elif len(path.arcs) == 1 and isinstance(segs[-1], Arc):  # the seed's form: free tip on path
        assert simulate_plan(plan, body="free").max_deviation_mm < 0.1


@pytest.mark.parametrize("bad", ["false", "yes", 1, None])
def test_rolled_must_be_a_bool(bad):
    """A string or a number for ``rolled`` was taken by its truth value ("false" planned for
    a rolled wire); a recipe's TOML was already refused (settings_from_mapping)."""
    from coast_vision.planner import PlanSettings

    with pytest.raises(SettingsError, match="rolled must be True or False"):
        PlanSettings(rolled=bad)
    assert PlanSettings(rolled=np.bool_(True)).rolled and not PlanSettings().rolled


@pytest.mark.parametrize("theta", [200.0, 270.0, 359.0])
def test_nearest_finds_points_past_half_a_turn_along_an_arc(theta, mech):
    """Points on an arc of more than 180 deg are on the path (distance 0, their own arc
    length): they were taken as past the arc's start and snapped to it (a point 200 deg along
    a 50 mm arc read 34.9 mm off the path), and a conforming tip on a 200 deg plan read
    17 mm off."""
    p = Path.from_params(10.0, 50.0, theta, "left")
    s = np.linspace(0.0, p.length_mm, 97)
    x, y, h = p.sample(s)
    d, s_near, h_near = p.nearest(x, y)
    np.testing.assert_allclose(d, 0.0, atol=1e-9)
    np.testing.assert_allclose(s_near, s, atol=1e-6)
    # a point 1 mm outside the arc, 250 deg along: 1 mm off
    if theta > 250.0:
        s1 = 10.0 + math.radians(250.0) * 50.0
        (x1,), (y1,), (h1,) = p.sample(np.array([s1]))
        d1, s1n, _ = p.nearest(np.array([x1 + math.sin(h1)]), np.array([y1 - math.cos(h1)]))
        assert d1[0] == pytest.approx(1.0, abs=1e-9) and s1n[0] == pytest.approx(s1, abs=1e-6)
    plan = plan_ftl(p, mech)
    sim = simulate_plan(plan, body="conforming")
    assert sim.max_deviation_mm < 1e-6


def test_a_plan_past_the_wound_wire_says_so(mech):
    """X_d past wound_length_mm (330 mm packaged; X_d's range is 1.5 m): a warning in the
    plan's meta, the sidecar and on stderr (it planned 613 mm of X_d without a word); the
    seed's path, within it, has none."""
    assert plan_ftl(Path.from_params(**SEED), mech).meta["warnings"] == []
    plan = plan_ftl(Path.from_params(500.0, 159.6, 40.45, "left"), mech)
    (w,) = plan.meta["warnings"]
    assert f"X_d reaches {plan.x_d_mm.max():.1f} mm, past the 330 mm" in w
    assert "wound_length_mm" in w
    assert plan.sidecar(inputs={})["warnings"] == [w]
