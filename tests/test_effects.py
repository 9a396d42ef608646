"""Candidate effects: registry, documentation, composition with the model, inverse."""

from __future__ import annotations

import numpy as np
import pytest

from coast_vision import effects as E
from coast_vision import model as M
from coast_vision.errors import DataError, ParamsError

REQUIRED = (
    "notch_friction",
    "spool_friction",
    "path_friction",
    "precurvature",
    "tendon_slack",
    "hysteresis",
    "low_stroke_compliance",
)


@pytest.fixture(scope="module")
def eq1():
    return M.load_params().replace(eta=1.0, mu_inn=0.0, mu_poly=0.0, kappa_pc_per_m=0.0)


@pytest.fixture(scope="module")
def pts(eq1):
    xb = np.array([30.0, 40.0, 50.0, 60.0, 30.0, 60.0])
    xd = np.array([200.0, 200.0, 250.0, 250.0, 100.0, 0.0])
    d = np.array([1, -1, 1, -1, 1, -1])
    return E.OperatingPoints.build(xb, xd, d, eq1)


def test_registry_has_required_documented_candidates():
    names = E.effect_names()
    for n in REQUIRED:
        assert n in names
    for n in names:
        eff = E.get_effect(n)
        doc = (eff.__doc__ or "").strip()
        assert len(doc) > 200, n  # a real paragraph of physics
        assert "Enters" in doc or "Modelled" in doc or "enters" in doc, n
        assert eff.parameters, n
        for p in eff.parameters:
            assert p.unit and p.lower < p.start < p.upper and p.lower <= p.neutral <= p.upper
        assert eff.separate_by
        d = eff.describe()
        assert d["name"] == n and len(d["parameters"]) == len(eff.parameters)


def test_unknown_effect_and_bad_values_raise():
    with pytest.raises(ParamsError, match="known effects"):
        E.get_effect("magic_friction")
    with pytest.raises(ParamsError, match="outside its bounds"):
        E.get_effect("tendon_slack").values({"slack_mm": -1.0})
    with pytest.raises(ParamsError, match="unknown parameter"):
        E.get_effect("tendon_slack").values({"slak_mm": 0.1})


@pytest.mark.parametrize(
    "effects",
    [
        [("notch_friction", [1.05])],
        [("notch_friction", [float("nan")])],
        [("tendon_slack", [-1.0])],
        [(E.TendonSlack, np.array([-1.0]))],
        {"notch_friction": [1.05]},
        {"notch_friction": {"eta": 1.05}},
    ],
    ids=["list", "list_nan", "list_negative_slack", "list_class", "dict_list", "dict"],
)
def test_every_form_of_the_effects_is_bounds_checked(eq1, effects):
    with pytest.raises(ParamsError, match="outside its bounds"):
        E.EffectModel.create(eq1, effects)
    with pytest.raises(ParamsError, match="outside its bounds"):  # built directly, too
        E.EffectModel(params=eq1, effects=effects)


def test_the_constructor_takes_every_form_create_does(eq1, pts):
    k = np.array([1.0, 4.0, 9.0, 16.0, 25.0, 36.0])
    ref = E.EffectModel.create(eq1, {"notch_friction": {"eta": 1.01}}).stroke(k, pts)
    for form in ({"notch_friction": {"eta": 1.01}}, [("notch_friction", [1.01])],
                 ((E.get_effect("notch_friction"), np.array([1.01])),)):
        em = E.EffectModel(params=eq1, effects=form)
        assert isinstance(em.effects, tuple) and em.effects[0][0].name == "notch_friction"
        assert np.array_equal(em.stroke(k, pts), ref)


def test_list_and_dict_forms_build_the_same_model(eq1, pts):
    k = np.array([1.0, 4.0, 9.0, 16.0, 25.0, 36.0])
    a = E.EffectModel.create(eq1, [("notch_friction", [1.01]), ("tendon_slack", [0.05])])
    b = E.EffectModel.create(
        eq1, {"notch_friction": {"eta": 1.01}, "tendon_slack": {"slack_mm": 0.05}}
    )
    assert np.array_equal(a.stroke(k, pts), b.stroke(k, pts))
    with pytest.raises(ParamsError, match="takes 1 value"):
        E.EffectModel.create(eq1, [("tendon_slack", [0.1, 0.2])])
    with pytest.raises(ParamsError, match="name or a \\(name, values\\) pair"):
        E.EffectModel.create(eq1, [("tendon_slack",)])


@pytest.mark.parametrize("tol", [0, 0.0, -1.0, float("nan"), float("inf")])
def test_effect_model_curvature_refuses_bad_tolerances(eq1, pts, tol):
    em = E.EffectModel.create(eq1)
    with pytest.raises(M.ModelArgumentError, match="tol_per_m = .* finite number > 0"):
        em.curvature(np.full(6, 0.2), pts, tol_per_m=tol)


def test_effect_model_curvature_tolerance_is_met(eq1, pts):
    em = E.EffectModel.create(eq1, {"tendon_slack": {"slack_mm": 0.02}})
    k = np.array([2.0, 5.0, 10.0, 20.0, 30.0, 8.0])
    xt = em.stroke(k, pts)
    for tol in (1e-3, 1e-10, 1e-300):
        assert np.abs(em.curvature(xt, pts, tol_per_m=tol) - k).max() <= max(tol, 1e-9)


def test_mismatched_shapes_name_the_arguments(eq1, pts):
    with pytest.raises(M.ModelArgumentError, match=r"x_b_mm \(3,\), x_d_mm \(2,\)"):
        E.OperatingPoints.build([30.0, 40.0, 50.0], [0.0, 1.0], None, eq1)
    with pytest.raises(M.ModelArgumentError, match=r"direction \(2,\) do not broadcast"):
        E.OperatingPoints.build([30.0, 40.0, 50.0], 0.0, ["up", "down"], eq1)
    em = E.EffectModel.create(eq1)
    with pytest.raises(M.ModelArgumentError, match=r"kappa_per_m \(4,\), pts \(6,\)"):
        em.stroke(np.ones(4), pts)
    with pytest.raises(M.ModelArgumentError, match=r"x_t_mm \(4,\), pts \(6,\)"):
        em.curvature(np.ones(4), pts)
    grid = em.stroke(np.array([[1.0], [2.0]]) * np.ones(6), pts)  # broadcasting shapes still work
    assert grid.shape == (2, 6)


def test_direction_sign():
    assert E.direction_sign(["up", "down", "pull", "release"]).tolist() == [1, -1, 1, -1]
    assert E.direction_sign(np.array([1, -1, 0])).tolist() == [1, -1, 0]
    with pytest.raises(DataError, match="row 2"):
        E.direction_sign(["up", "sideways"])


def test_no_effect_and_neutral_effects_equal_the_model(eq1, pts):
    k = np.array([0.0, 3.0, 10.0, 25.0, 40.0, 5.0])
    ref = M.tendon_stroke(k, pts.x_b_mm, pts.x_d_mm, eq1)
    assert np.allclose(E.EffectModel.create(eq1).stroke(k, pts), ref, atol=1e-12)
    neutral = {n: E.get_effect(n).neutral() for n in E.effect_names()}
    em = E.EffectModel.create(eq1, neutral)
    assert np.allclose(em.stroke(k, pts), ref, atol=1e-12)


def test_friction_effects_map_onto_eq4_keys(eq1, pts):
    k = np.array([2.0, 5.0, 10.0, 20.0, 30.0, 8.0])
    unit = M.elastic_stroke_unit(k, eq1)
    geo = M.geometric_stroke(k, pts.x_b_mm, eq1)
    # notch friction == Eq. (4) with eta
    em = E.EffectModel.create(eq1, {"notch_friction": {"eta": 1.006}})
    ref = M.tendon_stroke(k, pts.x_b_mm, pts.x_d_mm, eq1.replace(eta=1.006))
    assert np.allclose(em.stroke(k, pts), ref, rtol=1e-12)
    # spool friction == Eq. (4)'s spool factor with mu_inn
    em = E.EffectModel.create(eq1, {"spool_friction": {"mu_spool": 0.3}})
    f = M.spool_friction_factor(pts.x_d_mm, eq1.replace(mu_inn=0.3))
    assert np.allclose(em.stroke(k, pts), geo + f * unit, rtol=1e-12)
    # path friction == Eq. (4)'s path factor with mu_inn, mu_poly
    em = E.EffectModel.create(eq1, {"path_friction": {"mu_path_inn": 0.2, "mu_path_poly": 0.6}})
    f = M.path_friction_factor(pts.x_b_mm, eq1.replace(mu_inn=0.2, mu_poly=0.6))
    assert np.allclose(em.stroke(k, pts), geo + f * unit, rtol=1e-12)
    # all of Eq. (4) at once: spool, proximal, path with one mu_inn, notch with eta
    eq4 = M.load_params()
    em = E.EffectModel.create(
        eq1,
        {
            "notch_friction": {"eta": eq4.eta},
            "spool_friction": {"mu_spool": eq4.mu_inn},
            "proximal_friction": {"mu_proximal": eq4.mu_inn},
            "path_friction": {"mu_path_inn": eq4.mu_inn, "mu_path_poly": eq4.mu_poly},
        },
    )
    ref = M.tendon_stroke(k, pts.x_b_mm, pts.x_d_mm, eq4)
    assert np.allclose(em.stroke(k, pts), ref, rtol=1e-12)


def test_precurvature_is_the_model_key(eq1, pts):
    k = np.array([3.0, 5.0, 10.0, 20.0, 30.0, 8.0])
    em = E.EffectModel.create(eq1, {"precurvature": {"dkappa_pc_per_m": 2.5}})
    ref = M.tendon_stroke(k, pts.x_b_mm, pts.x_d_mm, eq1.replace(kappa_pc_per_m=2.5))
    assert np.allclose(em.stroke(k, pts), ref, rtol=1e-12)
    # rest shape: zero stroke shows the pre-curvature
    assert np.allclose(em.curvature(np.zeros(6), pts), 2.5)


def test_additive_effects(eq1, pts):
    k = np.array([0.0, 5.0, 10.0, 20.0, 30.0, 60.0])
    ref = E.EffectModel.create(eq1).stroke(k, pts)
    slack = E.EffectModel.create(eq1, {"tendon_slack": {"slack_mm": 0.07}}).stroke(k, pts)
    assert np.allclose(slack - ref, 0.07)
    hyst = E.EffectModel.create(eq1, {"hysteresis": {"hysteresis_mm": 0.08}}).stroke(k, pts)
    assert np.allclose(hyst - ref, 0.04 * pts.direction)
    comp = E.EffectModel.create(
        eq1, {"low_stroke_compliance": {"compliance_mm": 0.05, "kappa_0_per_m": 3.0}}
    ).stroke(k, pts)
    extra = comp - ref
    assert extra[0] == pytest.approx(0.0, abs=1e-15)
    assert np.all(np.diff(extra) > 0)  # saturating, increasing
    assert extra[-1] == pytest.approx(0.05, rel=1e-6)
    assert extra[1] == pytest.approx(0.05 * (1 - np.exp(-5 / 3)), rel=1e-9)


def test_inverse_round_trip_with_effects(eq1, pts):
    em = E.EffectModel.create(
        eq1,
        {
            "spool_friction": {"mu_spool": 0.2},
            "precurvature": {"dkappa_pc_per_m": 1.5},
            "tendon_slack": {"slack_mm": 0.03},
            "hysteresis": {"hysteresis_mm": 0.02},
            "low_stroke_compliance": {"compliance_mm": 0.04, "kappa_0_per_m": 4.0},
        },
    )
    k = np.array([2.0, 5.0, 12.0, 20.0, 35.0, 8.0])
    xt = em.stroke(k, pts)
    assert np.allclose(em.curvature(xt, pts), k, atol=1e-8)
    # below the rest stroke: the rest curvature (slack tendon)
    assert np.allclose(em.curvature(np.full(6, -0.5), pts), 1.5)
    # the composition without effects inverts like the model's own inverse
    base = E.EffectModel.create(eq1)
    xt = np.linspace(0.05, 1.0, 6)
    ref = M.curvature(xt, pts.x_b_mm, pts.x_d_mm, eq1)
    assert np.allclose(base.curvature(xt, pts), ref, atol=1e-7)


def test_contained_effects():
    eq4 = M.load_params()
    got = E.contained_effects(eq4)
    for n in ("notch_friction", "spool_friction", "path_friction", "proximal_friction"):
        assert n in got
    assert "precurvature" not in got and "tendon_slack" not in got
    eq1 = eq4.replace(eta=1.0, mu_inn=0.0, mu_poly=0.0)
    assert E.contained_effects(eq1) == ()
    assert "precurvature" in E.contained_effects(eq1.replace(kappa_pc_per_m=2.0))


def test_adding_a_candidate_is_one_class_and_a_registry_entry():
    from coast_vision.discrepancy import DiscrepancySettings, diagnose
    from coast_vision.sim.plant import simulate

    @E.register
    class StrokeGain(E.Effect):
        """Test-only: a transmission error, the tendon drive delivering a fixed fraction more or
        less stroke than commanded (a wrong shaft diameter in the counts-per-mm), so the whole
        kappa-X_t curve is stretched along X_t by the same factor at every X_b and X_d.
        Parameter: ``gain_error`` (dimensionless). Enters as an additive stroke
        ``gain_error * 0.02 mm * kappa`` (0.02 mm per 1/m is about Eq. (1)'s slope)."""

        name = "test_stroke_gain"
        summary = "test-only transmission gain error"
        parameters = (E.EffectParameter("gain_error", "-", -0.5, 0.5, 0.01, 0.0, 0.05, "gain"),)
        depends_on = ("x_t",)
        separate_by = "measure the tendon drive's stroke with a dial gauge"

        @classmethod
        def stroke_offset(cls, v, kappa, kappa_rest, pts):
            return v[0] * 0.02 * np.asarray(kappa, float)  # ~ X_t of Eq. (1) per 1/m

    try:
        assert "test_stroke_gain" in E.effect_names()
        pd = simulate({"test_stroke_gain": {"gain_error": 0.2}}, noise_per_m=0.3, seed=1)
        rep = diagnose(
            pd.measurements,
            settings=DiscrepancySettings(candidates=("test_stroke_gain", "tendon_slack")),
        )
        assert rep.effects_added == ("test_stroke_gain",)
    finally:
        del E.EFFECTS["test_stroke_gain"]


def test_settings_from_a_recipe_table():
    from coast_vision.discrepancy import DiscrepancySettings
    from coast_vision.errors import SettingsError
    from coast_vision.settings import settings_from_mapping

    s = settings_from_mapping(
        DiscrepancySettings, {"k_noise": 2, "candidates": ["tendon_slack", "hysteresis"]}
    )
    assert s.k_noise == 2.0 and s.candidates == ("tendon_slack", "hysteresis")
    with pytest.raises(SettingsError, match="k_nois"):
        settings_from_mapping(DiscrepancySettings, {"k_nois": 2})
