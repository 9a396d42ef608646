"""The discrepancy workflow on plants whose effects are hidden from it."""

from __future__ import annotations

import json

import numpy as np
import pytest

from coast_vision import discrepancy as D
from coast_vision.errors import DataError, OutputWriteError, ParamsError
from coast_vision.measurements import Measurements
from coast_vision.sim.plant import PlantDesign, plant_params, simulate

# one clear case per candidate (sizes well inside the plant's randomized ranges)
SINGLE = {
    "notch_friction": {"eta": 1.005},
    "spool_friction": {"mu_spool": 0.25},
    "proximal_friction": {"mu_proximal": 0.3},
    "path_friction": {"mu_path_inn": 0.1, "mu_path_poly": 0.5},
    "precurvature": {"dkappa_pc_per_m": 3.0},
    "tendon_slack": {"slack_mm": 0.06},
    "hysteresis": {"hysteresis_mm": 0.06},
    "low_stroke_compliance": {"compliance_mm": 0.08, "kappa_0_per_m": 3.0},
}


@pytest.mark.parametrize("name", sorted(SINGLE))
def test_each_candidate_alone_is_found_and_named(name):
    pd = simulate({name: SINGLE[name]}, noise_per_m=0.3, seed=11)
    rep = D.diagnose(pd.measurements)
    assert rep.effects_added[:1] == (name,)
    assert len(rep.effects_added) == 1
    assert rep.rmse_after_per_m <= 1.2 * 0.3
    assert rep.rmse_before_per_m > 2 * rep.rmse_after_per_m
    est = {p.name: p for p in rep.final_params if p.effect == name}
    for key, true in SINGLE[name].items():
        # fitted within 5 standard errors (or 5 % when the error is tiny)
        assert abs(est[key].value - true) <= max(5 * est[key].std, 0.05 * abs(true)), key


@pytest.mark.parametrize("seed", [1, 2])
def test_no_extra_effect_gets_none_added(seed):
    pd = simulate(None, noise_per_m=0.2 + 0.2 * seed / 2, seed=seed)
    rep = D.diagnose(pd.measurements)
    assert rep.effects_added == ()
    assert rep.rmse_after_per_m == pytest.approx(rep.rmse_before_per_m)
    assert any("No structure" in w for w in rep.where)


def test_notch_and_path_friction_are_reported_confounded():
    pd = simulate({"notch_friction": {"eta": 1.005}}, noise_per_m=0.3, seed=5)
    rep = D.diagnose(pd.measurements)
    assert rep.effects_added == ("notch_friction",)
    pairs = [set(c.effects) for c in rep.confounded]
    assert {"notch_friction", "path_friction"} in pairs
    c = next(c for c in rep.confounded if set(c.effects) == {"notch_friction", "path_friction"})
    assert "alpha_path" in c.separate_by or "tension" in c.separate_by


def test_a_pair_is_found():
    eff = {"spool_friction": {"mu_spool": 0.2}, "tendon_slack": {"slack_mm": 0.05}}
    pd = simulate(eff, noise_per_m=0.25, seed=3)
    rep = D.diagnose(pd.measurements)
    assert set(rep.effects_added) == set(eff)
    assert len(rep.steps) == 2
    assert rep.steps[0].rmse_per_m > rep.steps[1].rmse_per_m
    assert rep.rmse_after_per_m <= 1.2 * 0.25


def test_where_sentences_name_the_spool():
    pd = simulate({"spool_friction": {"mu_spool": 0.3}}, noise_per_m=0.3, seed=2)
    rep = D.diagnose(pd.measurements)
    text = " ".join(rep.where)
    assert "under-predicts the stroke" in text
    assert "X_d = 200 mm" in text and "X_d = 250 mm" in text
    assert "grows with the wire left on the spool" in text
    assert "95 % CI" in text
    # after the fix the residual is at the noise level
    assert "at the noise level" in rep.where_after[0]


def test_where_sentence_for_direction():
    pd = simulate({"hysteresis": {"hysteresis_mm": 0.08}}, noise_per_m=0.3, seed=2)
    rep = D.diagnose(pd.measurements, settings=D.DiscrepancySettings(candidates=("hysteresis",)))
    assert any(w.startswith("Direction matters") for w in rep.where)


def test_noise_sources_in_priority():
    des = PlantDesign(n_trials=2, n_steps=7, report_std=True)
    pd = simulate(None, design=des, noise_per_m=0.3, seed=4)
    m = pd.measurements
    # a value the user gives wins over anything in the data
    assert D.estimate_noise(m, noise_per_m=0.9) == (0.9, "--noise-per-m")
    sigma, src = D.estimate_noise(m)
    assert src == "replicate trials" and sigma == pytest.approx(0.3, rel=0.2)
    no_trial = Measurements.from_arrays(
        m.x_t_mm,
        m.x_b_mm,
        m.x_d_mm,
        m.kappa_per_m,
        direction=m.direction,
        kappa_std_per_m=np.full(m.n, 0.45),
    )
    assert D.estimate_noise(no_trial) == (pytest.approx(0.45), "kappa_std_per_m column")
    bare = Measurements.from_arrays(
        m.x_t_mm, m.x_b_mm, m.x_d_mm, m.kappa_per_m, direction=m.direction
    )
    assert D.estimate_noise(bare, noise_per_m=0.9) == (0.9, "--noise-per-m")
    sigma, src = D.estimate_noise(bare)
    assert src == "scatter within sweeps" and sigma == pytest.approx(0.3, rel=0.25)


def test_fast_inverse_matches_exact_bisection():
    eff = {
        "spool_friction": {"mu_spool": 0.2},
        "precurvature": {"dkappa_pc_per_m": 2.0},
        "low_stroke_compliance": {"compliance_mm": 0.05, "kappa_0_per_m": 2.0},
    }
    pd = simulate(eff, noise_per_m=0.0, seed=0)
    d = D._as_data(pd.measurements)
    params = plant_params("seed-eq1")
    ev = D._Evaluator(d, params, (), 160)
    from coast_vision.effects import get_effect

    struct = tuple(get_effect(n) for n in eff)
    theta = np.concatenate([get_effect(n).values(v) for n, v in eff.items()])
    fast = ev.kappa(struct, theta)
    assert np.max(np.abs(fast - pd.kappa_true_per_m)) < 0.02


def test_seed_eq4_base_refits_its_friction_and_finds_slack():
    pd = simulate({"tendon_slack": {"slack_mm": 0.08}}, base="seed-eq4", noise_per_m=0.3, seed=7)
    rep = D.diagnose(pd.measurements, base="seed-eq4")
    assert set(rep.free_base_params) == {"eta", "mu_inn", "mu_poly"}
    assert "spool_friction" in rep.base_contains
    assert rep.effects_added == ("tendon_slack",)
    assert rep.rmse_after_per_m <= 1.2 * 0.3


def test_report_dict_and_folder(tmp_path):
    pd = simulate({"tendon_slack": {"slack_mm": 0.05}}, noise_per_m=0.3, seed=1)
    rep = D.diagnose(
        pd.measurements, settings=D.DiscrepancySettings(candidates=("tendon_slack", "hysteresis"))
    )
    d = rep.to_dict()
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
        assert key in d
    step = d["steps"][0]
    assert step["effect"] == "tendon_slack"
    assert set(step) >= {"effect", "rmse_per_m", "score", "params"}
    assert "tendon_slack.slack_mm" in step["params"]
    json.dumps(d)
    rows = d["groups"]["rows"]
    assert len(rows) == 8 and len(rows[0]["rmse_per_m"]) == 2
    files = D.write_report(rep, tmp_path / "rep")
    names = {f.name for f in files}
    assert {
        "report.json",
        "report.md",
        "groups.csv",
        "residuals.csv",
        "residuals.png",
        "model_vs_data.png",
    } <= names
    for f in files:
        assert f.stat().st_size > 0
    md = (tmp_path / "rep" / "report.md").read_text()
    assert "tendon_slack" in md and "| X_d [mm] |" in md


def test_bad_inputs():
    m = Measurements.from_arrays([0.1, 0.2], [40, 40], [200, 200], [1.0, 2.0])
    with pytest.raises(DataError, match="at least 8"):
        D.diagnose(m)
    pd = simulate(None, noise_per_m=0.3, seed=0)
    with pytest.raises(ParamsError, match="seed-eq1"):
        D.diagnose(pd.measurements, base="seed-eq7")
    with pytest.raises(ParamsError, match="known effects"):
        D.DiscrepancySettings(candidates=("nonsense",))


def test_command_log_refuses_fractional_frames_and_binary_files(tmp_path):
    log = tmp_path / "log.csv"
    log.write_text("\ufeff# commands\nframe,x_t_mm,x_b_mm,x_d_mm\n0,1,40,200\n\n"
                   "1.0,2,40,200\n2.5,3,40,200\n", encoding="utf-8")
    with pytest.raises(DataError, match=r"whole numbers; line\(s\) 6 \(frame 2\.5\)"):
        D.read_command_log(log)  # the file's line, comments and the blank line counted
    log.write_text("frame,x_t_mm,x_b_mm,x_d_mm\n0,1,40,200\n1.0,2,40,200\n", encoding="utf-8-sig")
    got = D.read_command_log(log)  # a byte-order mark, and 1.0 is a whole number
    assert got["frame"].tolist() == [0, 1] and got["x_t_mm"].tolist() == [1.0, 2.0]
    dcm = tmp_path / "frame.dcm"
    dcm.write_bytes(b"\x00" * 128 + b"DICM\x02\x00\xd0\xff\xfe")
    with pytest.raises(DataError, match=r"frame\.dcm: cannot read \('utf-8' codec"):
        D.read_command_log(dcm)


@pytest.mark.parametrize("rows, says", [
    ("0,nan,40,200\n1,2,40,inf\n", r"commanded positions must be finite numbers; line\(s\) 4 "
                                    r"\(x_t_mm nan\), 5 \(x_d_mm inf\) are not"),
    ("0,1,40,200\n1,2,40,200\n1,3,40,200\n",
     r"each frame may have one row of commands; line\(s\) 6 \(frame 1, as on line 5\) repeat a "
     r"frame \(the later row would silently replace the earlier\)"),
    ("0,1,40,200\n1.0,3,40,200\n1,2,40,200\n", r"line\(s\) 6 \(frame 1, as on line 5\)"),
    ("-1,1,40,200\n0,2,40,200\n", r"frame indices count from 0; line\(s\) 4 \(frame -1\) are "
                                   r"negative"),
])
def test_command_log_refuses_nan_repeated_and_negative_frames(tmp_path, rows, says):
    """A NaN x_t was read as a command; a repeated frame index kept only the later row (the
    frame's curvature paired with it, the earlier row lost); frame -1 was read as a frame. Each
    is refused, naming the file's line (a comment and a blank line counted)."""
    log = tmp_path / "log.csv"
    log.write_text("# commands\nframe,x_t_mm,x_b_mm,x_d_mm\n\n" + rows, encoding="utf-8")
    with pytest.raises(DataError, match=says):
        D.read_command_log(log)


def test_report_is_written_all_or_none(tmp_path):
    pd = simulate(None, base="seed-eq4", noise_per_m=0.3, seed=7)
    rep = D.diagnose(pd.measurements, base="seed-eq4",
                     settings=D.DiscrepancySettings(candidates=("tendon_slack",)))
    out = tmp_path / "rep"
    (out / "rmse_steps.png").mkdir(parents=True)  # the last file cannot be written
    with pytest.raises(OutputWriteError, match="rmse_steps.png"):
        D.write_report(rep, out)
    assert [p.name for p in out.iterdir()] == ["rmse_steps.png"]
    (out / "rmse_steps.png").rmdir()
    files = D.write_report(rep, tmp_path / "new" / "rep")
    assert [f.name for f in files] == list(D.REPORT_FILES)
    assert json.loads(files[0].read_text())["base"] == rep.base


def test_without_direction_hysteresis_is_not_tested():
    """Sweeps one way only: hysteresis is not tested, and the reason says what the direction
    column holds (it said "needs a direction column" of a column of +1s)."""
    pd = simulate(None, design=PlantDesign(directions=("up",)), noise_per_m=0.3, seed=0)
    rep = D.diagnose(pd.measurements)
    (why,) = [t for t in rep.not_tested if t.startswith("hysteresis")]
    has_column = getattr(pd.measurements, "direction", None) is not None
    assert "swept both up and down" in why
    assert ("holds one sign only" if has_column else "there is none") in why


def test_end_to_end_camera_frames_with_hidden_effect():
    """Hidden spool friction, imaged by the camera renderer and measured by measure_tip."""
    from coast_vision.sim.camera import render

    des = PlantDesign(x_b_mm=(30.0, 50.0), x_d_mm=(200.0, 250.0), n_steps=7, kappa_max_per_m=25.0)
    pd = simulate({"spool_friction": {"mu_spool": 0.3}}, design=des, noise_per_m=0.0, seed=0)
    m = pd.measurements
    images = (
        render(
            kappa_per_m=float(k), x_b_mm=float(xb), mm_per_px=0.05, seed=i, width=720, height=540
        )[0]
        for i, (k, xb) in enumerate(zip(pd.kappa_true_per_m, m.x_b_mm, strict=True))
    )
    log = {
        "frame": np.arange(m.n),
        "x_t_mm": m.x_t_mm,
        "x_b_mm": m.x_b_mm,
        "x_d_mm": m.x_d_mm,
        "direction": np.where(m.direction > 0, "up", "down"),
    }
    meas = D.measurements_from_frames(images, log, mm_per_px=0.05)
    assert meas.n >= 0.9 * m.n
    rep = D.diagnose(meas)
    assert rep.noise_source == "kappa_std_per_m column"
    assert rep.effects_added == ("spool_friction",)
    est = next(p for p in rep.final_params if p.name == "mu_spool")
    assert est.value == pytest.approx(0.3, abs=0.03)
    assert rep.rmse_after_per_m < 0.2 * rep.rmse_before_per_m


def test_seed_story_eq1_base_against_eq4_data():
    """docs/seed_story.md, act 1: the friction effects are named and the RMSE reaches the noise."""
    pd = simulate(None, base="seed-eq4", noise_per_m=0.3, seed=7)
    rep = D.diagnose(pd.measurements, base="seed-eq1")
    assert rep.rmse_before_per_m > 30
    assert rep.rmse_after_per_m <= 1.2 * 0.3
    assert "spool_friction" in rep.effects_added
    assert all(e.endswith("_friction") for e in rep.effects_added)
    mu = next(p for p in rep.final_params if p.name == "mu_spool")
    assert mu.value == pytest.approx(0.26, abs=3 * mu.std + 0.005)
    assert any("path_friction" in c.effects for c in rep.confounded)
    # every (X_d, X_b) group ends at the noise level (the seed's Table II, after)
    assert max(g.rmse_per_m[-1] for g in rep.groups) < 1.5 * 0.3


def test_params_file_base_with_contained_effects(tmp_path):
    from coast_vision.model import write_params_toml

    params = plant_params("seed-eq1").replace(eta=1.004, kappa_pc_per_m=2.0)
    path = tmp_path / "rig.toml"
    write_params_toml(path, params)
    pd = simulate({"tendon_slack": {"slack_mm": 0.06}}, base=params, noise_per_m=0.3, seed=9)
    rep = D.diagnose(pd.measurements, base=path)
    assert set(rep.base_contains) == {"notch_friction", "precurvature"}
    assert set(rep.free_base_params) == {"eta", "kappa_pc_per_m"}
    assert rep.effects_added == ("tendon_slack",)
    est = {p.name: p.value for p in rep.final_params}
    assert est["eta"] == pytest.approx(1.004, abs=5e-4)
    assert est["kappa_pc_per_m"] == pytest.approx(2.0, abs=0.3)


def test_effect_outside_the_candidates_is_not_misnamed_but_described():
    """Hysteresis hidden, but not among the candidates: nothing is added, the sentences say why."""
    pd = simulate({"hysteresis": {"hysteresis_mm": 0.08}}, noise_per_m=0.3, seed=3)
    cands = ("notch_friction", "spool_friction", "tendon_slack", "precurvature")
    rep = D.diagnose(pd.measurements, settings=D.DiscrepancySettings(candidates=cands))
    assert rep.effects_added == ()
    assert rep.rmse_after_per_m > 3 * rep.noise_per_m
    assert "times the noise level" in rep.where_after[0]
    assert any(w.startswith("Direction matters") for w in rep.where_after)


def test_measurements_from_frames_says_why_no_frame_gave_a_curvature():
    """It said 'check --log frame numbers' whatever the reason: frames without a wire now give
    the first one's reason, a log naming no frame of the source its frame range, and a bad
    spacing is refused up front."""
    blank = [np.full((240, 320), 180, np.uint8) for _ in range(3)]
    log = {"frame": np.array([0, 1, 2]), "x_t_mm": np.array([0.1, 0.2, 0.3]),
           "x_b_mm": np.full(3, 40.0), "x_d_mm": np.full(3, 200.0)}
    with pytest.raises(DataError, match=r"none of the 3 frames the command log names gave a tip "
                                        r"curvature; the first: frame 0: no wire"):
        D.measurements_from_frames(blank, log, mm_per_px=0.05)
    far = {**log, "frame": np.array([10, 11, 12])}
    with pytest.raises(DataError, match=r"no frame of the source has an index the command log "
                                        r"names \(the log's frames 10-12\)"):
        D.measurements_from_frames(blank, far, mm_per_px=0.05)
    with pytest.raises(DataError, match="mm_per_px must be a positive number, got 0"):
        D.measurements_from_frames(blank, log, mm_per_px=0)


@pytest.mark.parametrize("bad", [0.0, -1.0, float("inf"), float("nan")])
def test_a_given_noise_level_must_be_finite_and_positive(bad):
    # (an infinite one was taken as the noise of every measurement)
    with pytest.raises(ParamsError, match="finite number > 0"):
        D.estimate_noise(None, noise_per_m=bad)


def test_measurements_from_frames_drops_a_frame_that_could_not_be_read():
    """A FrameReadError in a frame's place (read_frames(on_error="yield")) is dropped as a frame
    without a wire is, and said to on_frame; when every frame the log names is one, the error
    gives the first one's reason."""
    from coast_vision.errors import FrameReadError
    from coast_vision.sim.camera import render

    log = {"frame": np.array([0, 1, 2]), "x_t_mm": np.array([0.5, 1.0, 1.5]),
           "x_b_mm": np.array([40.0, 40.0, 40.0]), "x_d_mm": np.array([200.0, 200.0, 200.0])}
    imgs = [render(kappa_per_m=k, x_b_mm=40.0, mm_per_px=0.1, seed=i, width=640, height=480)[0]
            for i, k in enumerate((6.0, 12.0))]
    items = [imgs[0], FrameReadError("f1.png: cannot read: truncated PNG", index=1), imgs[1]]
    told = []
    meas = D.measurements_from_frames(items, log, mm_per_px=0.1,
                                      on_frame=lambda i, k: told.append((i, k is None)))
    assert told == [(0, False), (1, True), (2, False)]
    assert meas.x_t_mm.tolist() == [0.5, 1.5]
    assert meas.kappa_per_m == pytest.approx([6.0, 12.0], abs=0.3)
    with pytest.raises(DataError, match=r"none of the 3 frames .* the first: frame 0: a\.png: "
                       r"cannot read"):
        D.measurements_from_frames(
            [FrameReadError(f"{n}.png: cannot read", index=i) for i, n in enumerate("abc")],
            log, mm_per_px=0.1)
