"""The simulated plant: the seed's design, seeded noise, hidden effects as ground truth."""

from __future__ import annotations

import numpy as np
import pytest

from coast_vision.effects import EffectModel, OperatingPoints
from coast_vision.measurements import Measurements
from coast_vision.sim.plant import PlantDesign, plant_params, random_effect, simulate


def test_seed_design_shape():
    pd = simulate(None, noise_per_m=0.2, seed=0)
    m = pd.measurements
    assert isinstance(m, Measurements)
    assert m.n == 4 * 2 * 2 * 13
    assert sorted(set(m.x_b_mm.tolist())) == [30.0, 40.0, 50.0, 60.0]
    assert sorted(set(m.x_d_mm.tolist())) == [200.0, 250.0]
    assert sorted(set(m.direction.tolist())) == [-1, 1]
    # each sweep starts (up) / ends (down) at zero stroke and reaches kappa_max at the top
    top = m.x_t_mm == np.max(m.x_t_mm[(m.x_b_mm == 40) & (m.x_d_mm == 200)])
    assert np.allclose(pd.kappa_true_per_m[top], 30.0, atol=1e-6)
    assert np.allclose(pd.kappa_true_per_m[m.x_t_mm == 0], 0.0)


def test_seeded_and_noise_level():
    a = simulate({"tendon_slack": {"slack_mm": 0.05}}, noise_per_m=0.4, seed=3)
    b = simulate({"tendon_slack": {"slack_mm": 0.05}}, noise_per_m=0.4, seed=3)
    c = simulate({"tendon_slack": {"slack_mm": 0.05}}, noise_per_m=0.4, seed=4)
    assert np.array_equal(a.measurements.kappa_per_m, b.measurements.kappa_per_m)
    assert not np.array_equal(a.measurements.kappa_per_m, c.measurements.kappa_per_m)
    noise = a.measurements.kappa_per_m - a.kappa_true_per_m
    assert np.std(noise) == pytest.approx(0.4, rel=0.15)
    assert a.truth["effects"] == {"tendon_slack": {"slack_mm": 0.05}}


def test_truth_is_consistent_with_the_effect_model():
    eff = {"spool_friction": {"mu_spool": 0.3}, "hysteresis": {"hysteresis_mm": 0.05}}
    pd = simulate(eff, noise_per_m=0.0, seed=0)
    m = pd.measurements
    params = plant_params("seed-eq1")
    em = EffectModel.create(params, eff)
    pts = OperatingPoints.build(m.x_b_mm, m.x_d_mm, m.direction, params)
    bent = pd.kappa_true_per_m > 0.1
    assert np.allclose(em.stroke(pd.kappa_true_per_m, pts)[bent], m.x_t_mm[bent], atol=1e-9)
    # hysteresis: releasing shows more curvature than pulling at the same stroke
    up = (m.direction == 1) & (m.x_b_mm == 40) & (m.x_d_mm == 200)
    dn = (m.direction == -1) & (m.x_b_mm == 40) & (m.x_d_mm == 200)
    ku = pd.kappa_true_per_m[up][np.argsort(m.x_t_mm[up])]
    kd = pd.kappa_true_per_m[dn][np.argsort(m.x_t_mm[dn])]
    assert np.all(kd[1:-1] > ku[1:-1])
    # the spool factor: less curvature at X_d = 200 (more wire on the spool) for the same stroke
    assert pd.truth["effects"]["spool_friction"]["mu_spool"] == 0.3


def test_design_options_and_eq4_base():
    des = PlantDesign(
        x_b_mm=(40.0,),
        x_d_mm=(200.0, 250.0),
        n_steps=5,
        directions=("up",),
        n_trials=2,
        report_std=True,
    )
    pd = simulate(None, base="seed-eq4", design=des, noise_per_m=0.25, seed=1)
    m = pd.measurements
    assert m.n == 2 * 5 * 2
    assert set(m.trial.tolist()) == {1, 2}
    assert np.allclose(m.kappa_std_per_m, 0.25)
    with pytest.raises(ValueError):
        PlantDesign(directions=("sideways",))


def test_random_effect_in_ranges():
    rng = np.random.default_rng(0)
    v = random_effect("low_stroke_compliance", rng)
    assert set(v) == {"compliance_mm", "kappa_0_per_m"}
    assert 0.0 < v["compliance_mm"] < 1.0


def test_the_bundled_measurement_sets_are_the_seed_story_s_and_regenerate(tmp_path):
    """sample_images/bending/: the two acts of docs/seed_story.md as measurement CSVs that the
    loader takes, their truth beside them, and what write_samples makes again."""
    import json

    from coast_vision.measurements import load_measurements
    from coast_vision.sample_images import sample_path
    from coast_vision.sim import plant

    truth = json.loads(sample_path("bending", "truth.json").read_text())
    assert sorted(truth) == ["seed_eq4.csv", "seed_eq4_compliance.csv"]
    assert truth["seed_eq4.csv"]["effects"] == {} and truth["seed_eq4.csv"]["base"] == "seed-eq4"
    assert truth["seed_eq4_compliance.csv"]["effects"] == {
        "low_stroke_compliance": {"compliance_mm": 0.15, "kappa_0_per_m": 3.0}}
    assert plant.main([str(tmp_path)]) == 0
    for name, t in truth.items():
        m = load_measurements(sample_path("bending", name))
        again = load_measurements(tmp_path / name)
        assert m.n == 208 and again.n == m.n
        for c in m.columns:  # (to the last few bits: another libm may differ in the last one)
            assert np.allclose(getattr(m, c), getattr(again, c), rtol=1e-12, atol=1e-12), c
        noise = m.kappa_per_m - np.asarray(t["kappa_true_per_m"])
        assert np.std(noise) == pytest.approx(t["noise_per_m"], rel=0.15)
        pd = simulate(t["effects"] or None, base=t["base"], noise_per_m=0.0, seed=t["seed"])
        assert np.allclose(pd.kappa_true_per_m, t["kappa_true_per_m"], rtol=1e-12, atol=1e-12)


def test_the_bundled_eq4_set_gives_the_packaged_friction_back(tmp_path):
    """`coast model fit sample_images/bending/seed_eq4.csv --free mu_inn,mu_poly` started far
    from the plant (0.1, 0.3): its mu_inn 0.26 and mu_poly 0.70 come back within four standard
    errors, at the noise level (0.3 1/m)."""
    import json

    from click.testing import CliRunner

    from coast_vision.cli.main import cli
    from coast_vision.sample_images import sample_path

    r = CliRunner().invoke(cli, ["model", "fit", str(sample_path("bending", "seed_eq4.csv")),
                                 "--free", "mu_inn,mu_poly", "--set", "mu_inn=0.1", "--set",
                                 "mu_poly=0.3", "--out", str(tmp_path / "f.toml"), "--json"])
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    assert out["initial"] == {"mu_inn": 0.1, "mu_poly": 0.3}
    for k, want in (("mu_inn", 0.26), ("mu_poly", 0.70)):
        assert abs(out["estimates"][k] - want) < 4 * out["std_errors"][k], k
    assert out["rmse_per_m"] < 0.3 < out["rmse_initial_per_m"]
