"""Tests of coast_vision.model: section 6 of bending_model.md (worked example) and section 7
(invariants)."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from coast_vision.errors import DataError, ParamsError, PlanError
from coast_vision.model import (
    AxisLimits,
    ModelArgumentError,
    ModelDomainError,
    ModelParams,
    curvature,
    elastic_stroke_unit,
    fit_bounds,
    fit_params,
    friction_factor,
    geometric_stroke,
    load_mechanism,
    load_params,
    n_rot,
    notch_curvature,
    notch_friction_factor,
    notch_section,
    notch_tendon_shortening,
    parse_overrides,
    path_friction_factor,
    path_split,
    proximal_friction_factor,
    section_properties,
    spool_friction_factor,
    stroke_parts,
    sweep_design,
    tendon_path_length,
    tendon_stroke,
    write_fit_report,
    write_params_toml,
    york_stroke,
)

P = ModelParams()
NO_FRICTION = P.replace(eta=1.0, mu_inn=0.0, mu_poly=0.0)
XD_N0 = P.wound_length_mm  # n_rot = 0
XD_N1 = P.wound_length_mm - math.pi * (P.spool_od_mm + P.od_out_mm)  # n_rot = 1


# ---------------------------------------------------------------- section properties (2.3)


def _grid_section(od, idd, depth, n=3000):
    """Brute-force area, centroid and I of the notched annulus on an n x n grid."""
    r_o, r_i = od / 2, idd / 2
    d_c = depth - r_o
    h = 2 * r_o / n
    c = -r_o + h * (np.arange(n) + 0.5)
    x, y = np.meshgrid(c, c)
    rr = x**2 + y**2
    keep = (rr <= r_o**2) & (rr >= r_i**2) & (y >= d_c)
    area = keep.sum() * h * h
    ybar = (y * keep).sum() * h * h / area
    i_na = (((y - ybar) ** 2) * keep).sum() * h * h
    return area, ybar, i_na


@pytest.mark.parametrize(
    "od,idd,depth",
    [
        (0.480, 0.400, 0.341),  # Table I: lumen opened
        (0.480, 0.400, 0.030),  # cut inside the wall, lumen intact
        (0.480, 0.400, 0.450),  # past r_o + r_i: solid segment
        (0.480, 0.300, 0.200),  # thick wall, lumen opened below the centre
    ],
)
def test_notch_section_matches_brute_force_integration(od, idd, depth):
    sec = notch_section(od, idd, depth)
    area, ybar, i_na = _grid_section(od, idd, depth)
    assert sec.area_mm2 == pytest.approx(area, rel=1e-2)
    assert sec.ybar_mm == pytest.approx(ybar, abs=2e-4)
    assert sec.i_mm4 == pytest.approx(i_na, rel=2e-2)


def test_notch_section_table_one_values():
    sec = notch_section(0.480, 0.400, 0.341)
    assert sec.case == "lumen_open"
    assert sec.area_mm2 == pytest.approx(0.019248, abs=2e-6)
    assert sec.ybar_mm == pytest.approx(0.17925, abs=1e-5)
    assert sec.i_mm4 == pytest.approx(2.6635e-5, rel=1e-4)
    props = section_properties(P)
    assert props.n_out == 134
    assert props.dy_t_mm == pytest.approx(0.3413, abs=1e-4)
    assert P.E_gpa * 1e3 * props.i_out_mm4 == pytest.approx(1.1453, rel=1e-4)  # N mm^2


def test_notch_section_on_axis_and_whole_disc_limits():
    r_o, r_i = 0.24, 0.20
    half = notch_section(0.48, 0.40, r_o)  # cut exactly to the centre: half annulus
    assert half.ybar_mm == pytest.approx(4 * (r_o**3 - r_i**3) / (3 * math.pi * (r_o**2 - r_i**2)))
    assert half.area_mm2 == pytest.approx(math.pi * (r_o**2 - r_i**2) / 2)
    full = notch_section(0.48, 0.40, 0.0)  # no cut: the full annulus
    assert full.case == "lumen_intact"
    assert full.ybar_mm == pytest.approx(0.0, abs=1e-15)
    assert full.i_mm4 == pytest.approx(math.pi * (r_o**4 - r_i**4) / 4)
    assert full.i_mm4 == pytest.approx(1.3491e-3, rel=1e-4)


# ---------------------------------------------------------------- worked example (section 6)


def test_worked_example_tendon_path():
    length, l_cur, l_str = tendon_path_length(10.0, 40.0, P)
    assert l_str == pytest.approx(4.576, abs=1e-3)
    assert l_cur == pytest.approx(35.291, abs=1e-3)
    assert length == pytest.approx(39.8667, abs=1e-4)
    l_i, cur_i, _ = tendon_path_length(0.0, 40.0, P)
    assert l_i == pytest.approx(40.0001, abs=1e-4)
    assert cur_i == 0.0  # a chord, no wall contact


def test_worked_example_geometric_and_elastic():
    assert geometric_stroke(10.0, 40.0, P) == pytest.approx(0.1334, abs=5e-5)
    assert york_stroke(10.0, 40.0, P) == pytest.approx(0.1365, abs=5e-5)
    assert elastic_stroke_unit(10.0, P) == pytest.approx(0.0720, abs=5e-5)


def test_worked_example_friction():
    assert notch_friction_factor(40.0, P) == pytest.approx(1.5889, abs=1e-4)
    a_inn, a_poly = path_split(40.0, P)
    assert a_inn == pytest.approx(0.8378, abs=1e-4)
    assert a_poly == pytest.approx(0.7330, abs=1e-4)
    assert n_rot(XD_N0, P) == 0.0
    assert n_rot(XD_N1, P) == pytest.approx(1.0)
    assert friction_factor(40.0, XD_N0, P) == pytest.approx(4.965, abs=1e-3)
    assert friction_factor(40.0, XD_N1, P) == pytest.approx(25.43, abs=1e-2)
    # the product of the single factors
    f = (
        notch_friction_factor(40.0, P)
        * spool_friction_factor(XD_N1, P)
        * proximal_friction_factor(P)
        * path_friction_factor(40.0, P)
    )
    assert friction_factor(40.0, XD_N1, P) == pytest.approx(f, rel=1e-12)
    assert spool_friction_factor(XD_N1, P) == pytest.approx(math.exp(0.26 * 2 * math.pi))


def test_worked_example_stroke():
    assert tendon_stroke(10.0, 40.0, XD_N0, NO_FRICTION) == pytest.approx(0.205, abs=5e-4)
    assert tendon_stroke(10.0, 40.0, XD_N0, P) == pytest.approx(0.491, abs=5e-4)
    assert tendon_stroke(10.0, 40.0, XD_N1, P) == pytest.approx(1.964, abs=5e-4)
    parts = stroke_parts(10.0, 40.0, XD_N0, P)
    assert parts.friction_factor == pytest.approx(4.965, abs=1e-3)
    assert parts.x_t_mm == pytest.approx(parts.geometric_mm + parts.elastic_mm, rel=1e-12)
    assert set(parts.to_dict()) == {"x_t_mm", "geometric_mm", "elastic_mm", "friction_factor"}


def test_worked_example_pre_curvature_variants():
    pc = P.replace(kappa_pc_per_m=2.0)
    assert geometric_stroke(10.0, 40.0, pc) == pytest.approx(0.1074, abs=5e-5)
    nf = pc.replace(eta=1.0, mu_inn=0.0, mu_poly=0.0)
    assert tendon_stroke(10.0, 40.0, 0.0, nf) == pytest.approx(0.179, abs=5e-4)
    alt = nf.replace(elastic_reference="kappa_minus_pc")
    assert tendon_stroke(10.0, 40.0, 0.0, alt) == pytest.approx(0.165, abs=5e-4)


@pytest.mark.parametrize(
    "x_b,kappa,tangent,linear",
    [
        (5, 10, 0.0150, 0.0171),
        (10, 20, 0.0643, 0.0683),
        (40, 40, 0.5397, 0.5460),
        (75, 5, 0.1258, 0.1280),
    ],
)
def test_stroke_table_of_section_3_2(x_b, kappa, tangent, linear):
    assert geometric_stroke(kappa, x_b, P) == pytest.approx(tangent, abs=1e-4)
    assert york_stroke(kappa, x_b, P) == pytest.approx(linear, abs=1e-4)


# ---------------------------------------------------------------- invariants (section 7)


def test_geometric_stroke_zero_at_pc_and_increasing():
    for pp in (P, P.replace(kappa_pc_per_m=3.0), P.replace(e0_mm=0.0, e1_mm=0.1)):
        k = np.linspace(pp.kappa_pc_per_m, 80, 400)
        for x_b in (2.0, 30.0, 75.0):
            g = geometric_stroke(k, x_b, pp)
            assert g[0] == pytest.approx(0.0, abs=1e-12)
            assert np.all(np.diff(g) > 0)


def test_tangent_arc_agrees_with_york_within_a_few_percent():
    k = np.linspace(5, 60, 12)
    for x_b in (30.0, 40.0, 60.0, 75.0):
        ratio = geometric_stroke(k, x_b, P) / york_stroke(k, x_b, P)
        assert np.all(ratio < 1.0)
        assert np.all(ratio > 0.95)


def test_tangent_arc_asymptotics_sqrt_correction():
    # dL ~ (ybar + dw)(k - kpc) X_b - (1/3)(2 (dw - e0))^{3/2} (sqrt(k) - sqrt(kpc)), k in 1/mm
    props = section_properties(P)
    for kpc in (0.0, 2.0):
        pp = P.replace(kappa_pc_per_m=kpc)
        k = np.array([5.0, 20.0, 60.0])
        approx = york_stroke(k, 40.0, pp) - (2 * (props.delta_w_mm - props.e0_mm)) ** 1.5 / 3 * (
            np.sqrt(k * 1e-3) - np.sqrt(kpc * 1e-3)
        )
        geo = geometric_stroke(k, 40.0, pp)
        assert np.allclose(geo, approx, rtol=5e-3)
        # the correction explains most of the gap to the linear law
        assert np.all(np.abs(geo - approx) < 0.1 * np.abs(geo - york_stroke(k, 40.0, pp)))


@pytest.mark.parametrize("e1", [None, 0.10, 0.0])
def test_chord_and_wrap_regimes_meet_continuously(e1):
    pp = P.replace(e1_mm=e1)
    props = section_properties(pp)
    x_b = 5.0
    # find the kappa where theta = beta_0 + beta_1 by bisection on the regime flag
    lo, hi = 1e-3, 200.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        _, cur, _ = tendon_path_length(mid, x_b, pp)
        lo, hi = (lo, mid) if cur > 0 else (mid, hi)
    k_star = 0.5 * (lo + hi)
    assert 0.1 < k_star < 200  # contact starts inside the range
    if e1 is None:  # contact starts near kappa = 2 (delta_w - e0) / X_b^2 (section 3.2)
        k_contact = 2 * (props.delta_w_mm - props.e0_mm) / x_b**2 * 1e3
        assert k_star == pytest.approx(k_contact, rel=0.05)
    below = tendon_path_length(k_star * (1 - 1e-11), x_b, pp)
    above = tendon_path_length(k_star * (1 + 1e-11), x_b, pp)
    assert below[1] == 0.0 and above[1] >= 0.0
    assert above[0] == pytest.approx(below[0], abs=1e-9)
    # and the slope is continuous too (a taut string's length is C^1 across first contact)
    eps = 1e-4 * k_star
    s_below = (below[0] - tendon_path_length(k_star - eps, x_b, pp)[0]) / eps
    s_above = (tendon_path_length(k_star + eps, x_b, pp)[0] - above[0]) / eps
    assert s_above == pytest.approx(s_below, rel=2e-2)


def test_straight_path_exact_limit():
    length, cur, straight = tendon_path_length(0.0, 40.0, P)
    assert length == pytest.approx(math.hypot(40.0, 0.162 - 0.057), rel=1e-15)
    near, _, _ = tendon_path_length(1e-9, 40.0, P)
    assert near == pytest.approx(length, abs=1e-10)


def test_york_notch_round_trip():
    k = np.array([0.0, 1.0, 10.0, 200.0, 900.0])
    dl = notch_tendon_shortening(k, P)
    assert np.allclose(notch_curvature(dl, P), k, rtol=1e-12, atol=1e-12)
    # the per-notch joint angle for Table I at 10 1/m is about 0.006 rad (section 3.1)
    ybar = section_properties(P).ybar_mm
    assert notch_tendon_shortening(10.0, P) / (0.2 + ybar) == pytest.approx(0.0029, abs=1e-4)


def test_notch_functions_refuse_closures_past_the_notch():
    # the notch closes when the centre axis in the cut bends to radius r_o; the tendon has then
    # shortened by theta_j_max (r_i + ybar), less than the notch height
    props = section_properties(P)
    k_close = 1e3 / (P.od_out_mm / 2)
    dl_close = props.theta_j_max_rad * (P.id_out_mm / 2 + props.ybar_mm)
    assert 0 < dl_close < P.notch_height_mm
    assert notch_tendon_shortening(k_close, P) == pytest.approx(dl_close, rel=1e-12)
    assert notch_curvature(dl_close, P) == pytest.approx(k_close, rel=1e-9)
    rng = np.random.default_rng(11)
    dl = np.sort(rng.uniform(0.0, dl_close, 200))
    k = notch_curvature(dl, P)
    assert np.all(np.diff(k) > 0) and np.all((k >= 0) & (k <= k_close))  # monotone, bounded
    for bad in (10.0, -0.1, dl_close * 1.001, [0.1, 0.3]):
        with pytest.raises(ModelDomainError, match=r"dl_mm = .*valid range \[0, 0\.2623"):
            notch_curvature(bad, P)
    for bad in (-1.0, 5000.0):
        with pytest.raises(ModelDomainError, match=r"kappa_per_m = .*valid range \[0, 4166"):
            notch_tendon_shortening(bad, P)
    assert math.isnan(notch_curvature(float("nan"), P))  # NaN propagates


@pytest.mark.parametrize(
    "call",
    [
        lambda k, xb: tendon_path_length(k, xb, P),
        lambda k, xb: york_stroke(k, xb, P),
        lambda k, xb: geometric_stroke(k, xb, P),
        lambda k, xb: elastic_stroke_unit(k, P),
    ],
    ids=["path", "york", "geometric", "elastic"],
)
def test_stroke_terms_share_one_domain(call):
    kmax = section_properties(P).kappa_max_per_m
    for k in (1e6, -1.0, kmax * 1.001):
        with pytest.raises(ModelDomainError, match=r"kappa_per_m = .*valid range \[0, 1235\.85\]"):
            call(k, 50.0)
    assert np.all(np.isfinite(call(np.array([0.0, 10.0, kmax]), 50.0)))
    assert math.isnan(float(np.asarray(call(float("nan"), 50.0)).ravel()[0]))


def test_bending_length_domain_is_checked_by_every_stroke_term():
    for fn in (tendon_path_length, york_stroke, geometric_stroke):
        for xb in (-1.0, 500.0):
            with pytest.raises(ModelDomainError, match=r"x_b_mm = .* outside \[0, 75\] mm"):
                fn(10.0, xb, P)


def test_friction_factor_is_one_without_friction():
    xb = np.linspace(0, 75, 7)
    xd = np.array([0.0, 100.0, 330.0, 1000.0])[:, None]
    assert np.allclose(friction_factor(xb, xd, NO_FRICTION), 1.0, atol=1e-15)
    no_angles = P.replace(alpha_o_rad=0.0, alpha_path_rad=0.0, wound_length_mm=0.0)
    assert friction_factor(0.0, 50.0, no_angles) == pytest.approx(1.0, abs=1e-15)
    # friction only raises the stroke
    assert np.all(friction_factor(xb, xd, P) > 1.0)


def test_stroke_is_linear_in_ei_over_dyt():
    base = stroke_parts(12.0, 50.0, 200.0, P)
    i_out = section_properties(P).i_out_mm4
    double = stroke_parts(12.0, 50.0, 200.0, P.replace(i_out_mm4=2 * i_out))
    stiff = stroke_parts(12.0, 50.0, 200.0, P.replace(E_gpa=2 * P.E_gpa))
    assert double.geometric_mm == pytest.approx(base.geometric_mm, rel=1e-14)
    assert double.elastic_mm == pytest.approx(2 * base.elastic_mm, rel=1e-12)
    assert stiff.elastic_mm == pytest.approx(2 * base.elastic_mm, rel=1e-12)
    # dy_t = ybar + r_i - r_t: a thicker tendon shortens the arm
    arm = section_properties(P).dy_t_mm
    thick = P.replace(tendon_od_mm=0.096)
    arm2 = section_properties(thick).dy_t_mm
    assert arm2 == pytest.approx(arm - 0.01)


def test_york_stroke_model_option():
    pp = P.replace(stroke_model="york")
    assert geometric_stroke(10.0, 40.0, pp) == pytest.approx(york_stroke(10.0, 40.0, P))


# ---------------------------------------------------------------- inverse


@pytest.mark.parametrize(
    "pp",
    [
        P,
        P.replace(kappa_pc_per_m=2.0),
        P.replace(stroke_model="york"),
        P.replace(kappa_pc_per_m=1.0, elastic_reference="kappa_minus_pc"),
        NO_FRICTION,
    ],
    ids=["default", "pc2", "york", "pc_minus", "nofriction"],
)
def test_curvature_round_trip_vectorised(pp):
    rng = np.random.default_rng(5)
    n = 20000
    k = rng.uniform(pp.kappa_pc_per_m, 150.0, n)
    xb = rng.uniform(0.0, 75.0, n)
    xd = rng.uniform(0.0, 600.0, n)
    xt = tendon_stroke(k, xb, xd, pp)
    assert np.abs(curvature(xt, xb, xd, pp) - k).max() < 1e-6


def test_curvature_scalar_broadcast_slack_and_stop():
    xt = tendon_stroke(10.0, 40.0, XD_N0, P)
    k = curvature(xt, 40.0, XD_N0, P)
    assert isinstance(k, float) and k == pytest.approx(10.0, abs=1e-8)
    grid = curvature(np.array([[0.1], [0.3]]), np.array([30.0, 40.0, 50.0]), 200.0, P)
    assert grid.shape == (2, 3)
    assert np.all(np.diff(grid, axis=0) > 0)  # more stroke, more curvature
    assert np.all(np.diff(grid, axis=1) < 0)  # longer segment, less curvature (more friction too)
    # slack: at or below the stroke at kappa_pc the answer is kappa_pc
    assert curvature(-0.2, 40.0, 200.0, P) == 0.0
    pc = P.replace(kappa_pc_per_m=2.0)
    slack = tendon_stroke(2.0, 40.0, 200.0, pc)
    assert slack > 0  # the seed's "* kappa" form stretches the tendon already at kappa_pc
    assert curvature([0.0, 0.5 * slack, slack], 40.0, 200.0, pc).tolist() == [2.0, 2.0, 2.0]
    # hard stop and NaN
    kmax = section_properties(P).kappa_max_per_m
    assert curvature(1e4, 40.0, 200.0, P) == pytest.approx(kmax)
    assert math.isnan(curvature(float("nan"), 40.0, 200.0, P))


@settings(max_examples=60, deadline=None)
@given(
    k=st.floats(0.0, 300.0),
    xb=st.floats(0.0, 75.0),
    xd=st.floats(0.0, 1500.0),
    eta=st.floats(1.0, 1.02),
    mu=st.floats(0.0, 1.0),
)
def test_round_trip_property(k, xb, xd, eta, mu):
    pp = P.replace(eta=eta, mu_inn=mu, mu_poly=mu)
    xt = tendon_stroke(k, xb, xd, pp)
    assert curvature(xt, xb, xd, pp) == pytest.approx(k, abs=1e-6)


def test_curvature_refuses_bad_iteration_caps_and_tolerances():
    xt = tendon_stroke(5.658966119109108, 50.0, 200.0, P)
    assert curvature(xt, 50.0, 200.0, P) == pytest.approx(5.658966119109108, abs=1e-9)
    for bad in (0, -3, 2.0, True):
        with pytest.raises(ModelArgumentError, match="max_iter = .* integer >= 1"):
            curvature(xt, 50.0, 200.0, P, max_iter=bad)
    for bad in (0, -1.0, float("nan"), float("inf")):
        with pytest.raises(ModelArgumentError, match="tol_per_m = .* finite number > 0"):
            curvature(xt, 50.0, 200.0, P, tol_per_m=bad)
    assert issubclass(ModelArgumentError, ParamsError)
    assert issubclass(ModelArgumentError, ValueError)


def test_curvature_never_returns_an_unconverged_value():
    rng = np.random.default_rng(7)
    k = rng.uniform(1.0, 200.0, 50)
    xb = rng.uniform(5.0, 75.0, 50)
    xt = tendon_stroke(k, xb, 200.0, P)
    # a legitimate but too small cap: an error naming the points, not the bracket's midpoint
    with pytest.raises(ModelArgumentError, match=r"of 50 point\(s\) did not converge.*max_iter"):
        curvature(xt, xb, 200.0, P, max_iter=2)
    # a tolerance below the floating-point resolution is met at that resolution, not refused
    assert np.abs(curvature(xt, xb, 200.0, P, tol_per_m=1e-300) - k).max() < 1e-9


def test_domain_errors_name_the_input():
    with pytest.raises(ModelDomainError, match="below the pre-curvature"):
        tendon_stroke(1.0, 40.0, 0.0, P.replace(kappa_pc_per_m=2.0))
    with pytest.raises(ModelDomainError, match="x_b_mm = 80"):
        tendon_stroke(1.0, 80.0, 0.0, P)
    with pytest.raises(ModelDomainError, match="x_d_mm = -1"):
        curvature(0.2, 40.0, -1.0, P)
    with pytest.raises(ModelDomainError, match="hard stop"):
        tendon_stroke(5000.0, 40.0, 0.0, P)
    assert issubclass(ModelDomainError, PlanError)


@pytest.mark.parametrize(
    "call,names",
    [
        (lambda: tendon_stroke([1.0, 2.0, 3.0], [30.0, 40.0], 200.0, P), "kappa_per_m (3,), x_b"),
        (lambda: stroke_parts(1.0, [30.0, 40.0], [0.0, 1.0, 2.0], P), "x_b_mm (2,), x_d_mm (3,)"),
        (lambda: curvature([0.1, 0.2, 0.3], [30.0, 40.0], 200.0, P), "x_t_mm (3,), x_b_mm (2,)"),
        (lambda: geometric_stroke([1.0, 2.0, 3.0], [30.0, 40.0], P), "kappa_per_m (3,), x_b"),
        (lambda: tendon_path_length(np.ones((2, 3)), [30.0, 40.0], P), "kappa_per_m (2, 3)"),
        (lambda: york_stroke([1.0, 2.0, 3.0], [30.0, 40.0], P), "x_b_mm (2,)"),
        (lambda: friction_factor([30.0, 40.0], [0.0, 1.0, 2.0], P), "x_b_mm (2,), x_d_mm (3,)"),
    ],
    ids=["tendon_stroke", "stroke_parts", "curvature", "geometric", "path", "york", "friction"],
)
def test_mismatched_shapes_name_the_arguments(call, names):
    with pytest.raises(ModelArgumentError, match=re.escape(names) + ".*do not broadcast"):
        call()


def test_sweep_design_refuses_designs_without_points():
    for kwargs, match in (
        ({"n_strokes": -1}, "n_strokes = -1 must be an integer >= 2"),
        ({"n_strokes": 1}, "n_strokes = 1"),
        ({"n_strokes": 2.5}, "n_strokes = 2.5"),
        ({"x_b_mm": ()}, r"x_b_mm = \(\) must be"),
        ({"x_d_mm": []}, r"x_d_mm = \[\] must be"),
        ({"x_b_mm": [30.0, float("nan")]}, "x_b_mm = .* finite"),
        ({"kappa_end_per_m": float("nan")}, "kappa_end_per_m = nan"),
    ):
        with pytest.raises(ModelArgumentError, match=match):
            sweep_design(P, **kwargs)
    xt, xb, xd, k = sweep_design(P, x_b_mm=40.0, x_d_mm=200.0, n_strokes=2)
    assert xt.shape == (2,) and xt[0] == 0.0 and k[-1] == pytest.approx(30.0, abs=1e-6)


def test_fit_bounds_of_an_unknown_key_lists_the_known_ones():
    with pytest.raises(ParamsError, match="unknown model parameter.*bogus.*valid keys are: E_gpa"):
        fit_bounds("bogus", P)
    with pytest.raises(ParamsError, match="cannot fit the option"):
        fit_bounds("stroke_model", P)
    assert fit_bounds("eta", P) == (1.0, 1.1)


# ---------------------------------------------------------------- parameters and files


def test_params_validation_names_key_and_range():
    with pytest.raises(ParamsError, match=r"unknown model parameter.*etta.*valid keys are: E_gpa"):
        P.replace(etta=1.0)
    with pytest.raises(ParamsError, match=r"eta = 0.9 .*\[1, 1.1\]"):
        ModelParams(eta=0.9)
    with pytest.raises(ParamsError, match=r"mu_poly = 2.5 .*\[0, 2\]"):
        ModelParams(mu_poly=2.5)
    with pytest.raises(ParamsError, match="id_out_mm = 0.5.*below od_out_mm"):
        ModelParams(id_out_mm=0.5)
    with pytest.raises(ParamsError, match="notch_depth_mm = 0.5"):
        ModelParams(notch_depth_mm=0.5)
    with pytest.raises(ParamsError, match="kappa_pc_per_m = -1 .*mirrors the tendon geometry"):
        ModelParams(kappa_pc_per_m=-1.0)
    with pytest.raises(ParamsError, match="alpha_o_rad"):
        ModelParams(alpha_o_rad=-0.1)
    with pytest.raises(ParamsError, match="stroke_model"):
        ModelParams(stroke_model="spline")
    with pytest.raises(ParamsError, match="E_gpa must be a number"):
        ModelParams(E_gpa="stiff")
    with pytest.raises(ParamsError, match="must be finite"):
        ModelParams(mu_inn=float("nan"))


def test_packaged_file_and_defaults_agree():
    assert load_params() == ModelParams()
    assert load_mechanism().params == ModelParams()


def test_a_file_that_sets_nothing_is_refused_not_read_as_the_packaged_mechanism(tmp_path):
    """An empty (or all-comment) parameters or mechanism file stood silently for the packaged
    mechanism; a file that sets one key still takes the rest from it."""
    for text in ("", "# my rig, to be filled in\n\n"):
        f = tmp_path / "rig.toml"
        f.write_text(text)
        for load in (load_params, load_mechanism):
            with pytest.raises(ParamsError, match=r"rig.toml sets nothing .*leave the file out"):
                load(f)
    f.write_text("[model]\neta = 1.004\n")
    m = load_mechanism(f)
    assert m.params == ModelParams(eta=1.004) and m.limits == load_mechanism().limits


def test_load_params_files_and_overrides(tmp_path):
    model_file = tmp_path / "rig.toml"
    model_file.write_text("[model]\neta = 1.004\nmu_inn = 0.3\n[limits.x_t]\nmin_mm = 0\n")
    p = load_params(model_file, overrides=parse_overrides(["mu_poly=0.5", "e0_mm = 0.0"]))
    assert (p.eta, p.mu_inn, p.mu_poly, p.e0_mm) == (1.004, 0.3, 0.5, 0.0)
    assert p.E_gpa == 43.0  # unlisted keys keep their defaults
    top = tmp_path / "fitted.toml"
    write_params_toml(top, p, comment="fitted on test data")
    assert load_params(top) == p
    assert top.read_text().startswith("# fitted on test data")
    bad = tmp_path / "bad.toml"
    bad.write_text("eta = 1.0\nmu_in = 0.2\n")
    with pytest.raises(ParamsError, match=r"bad.toml.*mu_in"):
        load_params(bad)
    with pytest.raises(ParamsError, match="--set.*eta = 3"):
        load_params(overrides={"eta": "3"})
    with pytest.raises(ParamsError, match="no such file"):
        load_params(tmp_path / "missing.toml")
    with pytest.raises(ParamsError, match="KEY=VALUE"):
        parse_overrides(["eta"])


def _packaged_text() -> str:
    from coast_vision.model import default_mechanism_path

    return default_mechanism_path().read_text(encoding="utf-8")


def test_a_misspelt_table_or_key_is_refused_not_left_unread(tmp_path):
    """A table no loader reads ([limit.x_t] for [limits.x_t], [orientatoin]) was silently
    ignored when the file had a [model] table, so the packaged limits stood in for the user's and
    a plan went past their limit; now every such table or key is refused, naming the file, what
    was seen and the close spelling."""
    from coast_vision.planner import Path, plan_ftl

    f = tmp_path / "m.toml"
    tight = _packaged_text().replace("max_mm = 5.0", "max_mm = 0.5")
    f.write_text(tight)  # spelt right: the tight limit is read, and the planner refuses
    assert load_mechanism(f).limits["x_t"].max_mm == 0.5
    with pytest.raises(PlanError, match=r"x_t would go above its max 0.5 mm"):
        plan_ftl(Path.from_params(40.0, 159.6, 40.45, "left"), load_mechanism(f))
    for old, new, said in (
        ("[limits.x_t]", "[limit.x_t]", r"unknown table \[limit\] \(did you mean 'limits'\?\)"),
        ("[orientation]", "[orientatoin]",
         r"unknown table \[orientatoin\] \(did you mean 'orientation'\?\)"),
        ("[limits.x_t]", "[limits.x_q]", r"unknown axis in \[limits\]: x_q"),
        ("max_mm = 0.5", "max_m = 0.5",
         r"unknown key\(s\) in \[limits.x_t\]: max_m \(did you mean 'max_mm'\?\)"),
        ('notch_side = "left"', 'notch_sied = "left"',
         r"unknown key\(s\) in \[orientation\]: notch_sied \(did you mean 'notch_side'\?\)"),
        ("[model]\n", "colour = 3\n[model]\n", r"the key colour is outside any table"),
    ):
        assert old in tight
        f.write_text(tight.replace(old, new, 1))
        for load in (load_mechanism, load_params):  # --mechanism, --params and --base alike
            with pytest.raises(ParamsError, match=rf"m.toml: {said}"):
                load(f)
    f.write_text("orientation = 'left'\n[model]\neta = 1.0\n")
    with pytest.raises(ParamsError, match=r"\[orientation\] must be a table"):
        load_mechanism(f)
    f.write_text("eta = 1.0\n[fitt]\nrmse = 0.3\n")  # a file without [model] likewise
    with pytest.raises(ParamsError, match=r"unknown table \[fitt\].*the tables are \[model\]"):
        load_params(f)
    f.write_text("[model]\netaa = 1.0\n")
    with pytest.raises(ParamsError, match=r"etaa \(did you mean 'eta'\?\)"):
        load_mechanism(f)
    with pytest.raises(ParamsError, match=r"'limits.x_t.max' \(did you mean 'limits.x_t.max_mm'"):
        load_mechanism(overrides={"limits.x_t.max": "4"})


def test_every_file_the_project_writes_or_ships_loads_back(tmp_path):
    """The refusal of unknown tables and keys leaves the packaged mechanism (copied, comments and
    all) and a fitted-params file (comment lines, string keys) loading as they were written."""
    copy = tmp_path / "mine.toml"
    copy.write_text(_packaged_text())
    assert load_mechanism(copy) == load_mechanism() and load_params(copy) == ModelParams()
    fitted = P.replace(eta=1.004, mu_inn=0.31, stroke_model="york")
    out = tmp_path / "fitted.toml"
    write_params_toml(out, fitted, comment='fitted on "x.csv"\neta = 1.004 +- 0.001')
    assert load_params(out) == fitted
    m = load_mechanism(out)  # --mechanism fitted.toml: the packaged limits, the fitted model
    assert m.params == fitted and m.limits == load_mechanism().limits


def test_a_file_that_is_not_utf8_text_is_a_params_error(tmp_path):
    f = tmp_path / "latin1.toml"
    f.write_bytes("# méca\n[model]\neta = 1.0\n".encode("latin-1"))
    for load in (load_mechanism, load_params):
        with pytest.raises(ParamsError, match=r"cannot read .*latin1.toml: not UTF-8 text"):
            load(f)


def test_load_mechanism_limits_transmissions_and_dotted_overrides(tmp_path):
    m = load_mechanism()
    assert m.limits["x_b"] == AxisLimits(0.0, 75.0, 5.0, 20.0)
    assert m.limits["x_t"].max_mm == 5.0
    assert m.transmission["x_d"].counts_per_mm == pytest.approx(4560.0 / 105.22)
    assert m.notch_side == "left"
    m2 = load_mechanism(
        overrides={"limits.x_t.max_mm": "4", "orientation.notch_side": "right", "eta": "1.0"}
    )
    assert m2.limits["x_t"].max_mm == 4.0 and m2.notch_side == "right" and m2.params.eta == 1.0
    assert m2.limits["x_b"] == m.limits["x_b"]
    with pytest.raises(ParamsError, match="notch_side"):
        load_mechanism(overrides={"orientation.notch_side": "up"})
    f = tmp_path / "m.toml"
    f.write_text("[model]\neta = 1.0\n[limits.x_t]\nmin_mm = 0\nmax_mm = 5\nv_max = 1\n")
    with pytest.raises(ParamsError, match=r"unknown key\(s\) in \[limits.x_t\]: v_max"):
        load_mechanism(f)
    f.write_text("[model]\neta = 1.0\n")  # other sections from the packaged file
    assert load_mechanism(f).limits == m.limits
    assert set(m.to_dict()) == {"params", "limits", "transmission", "notch_side"}


# ---------------------------------------------------------------- fit


def _synthetic(truth, *, sigma, seed, x_d=(200.0, 250.0)):
    from coast_vision.measurements import Measurements

    xt, xb, xd, k = sweep_design(truth, x_d_mm=x_d)
    rng = np.random.default_rng(seed)
    return Measurements.from_arrays(xt, xb, xd, k + rng.normal(0.0, sigma, k.size))


TRUTH = P.replace(eta=1.0080, mu_inn=0.30, mu_poly=0.62)


def test_fit_recovers_noise_free_truth():
    fit = fit_params(_synthetic(TRUTH, sigma=1e-6, seed=0), params=P)
    assert fit.success
    assert fit.estimates["eta"] == pytest.approx(TRUTH.eta, abs=1e-7)
    assert fit.estimates["mu_inn"] == pytest.approx(TRUTH.mu_inn, abs=1e-5)
    assert fit.estimates["mu_poly"] == pytest.approx(TRUTH.mu_poly, abs=1e-5)
    assert fit.rmse_per_m < 1e-5
    assert fit.rmse_initial_per_m > 1.0  # the start (the seed's values) was really off
    assert fit.params == P.replace(**fit.estimates)


def test_fit_with_noise_standard_errors_and_groups():
    sigma = 0.2
    data = _synthetic(TRUTH, sigma=sigma, seed=4)
    fit = fit_params(data, params=P)
    for k in fit.free:
        assert abs(fit.estimates[k] - getattr(TRUTH, k)) < 4 * fit.std_errors[k]
    assert fit.rmse_per_m == pytest.approx(sigma, rel=0.15)
    assert fit.correlation.shape == (3, 3)
    assert np.allclose(np.diag(fit.correlation), 1.0)
    assert np.allclose(fit.correlation, fit.correlation.T)
    # per (X_d, X_b) group RMSE as in the seed's Table II
    assert [(g.x_d_mm, g.x_b_mm) for g in fit.groups] == [
        (xd, xb) for xd in (200.0, 250.0) for xb in (30.0, 40.0, 50.0, 60.0)
    ]
    g0 = fit.groups[0]
    idx = data.groups()[(200.0, 30.0)]
    assert g0.n == 20
    assert g0.rmse_fitted_per_m == pytest.approx(np.sqrt(np.mean(fit.residuals_per_m[idx] ** 2)))
    # standard errors scale with the noise
    fit2 = fit_params(_synthetic(TRUTH, sigma=2 * sigma, seed=4), params=P)
    ratio = fit2.std_errors["mu_inn"] / fit.std_errors["mu_inn"]
    assert ratio == pytest.approx(2.0, rel=0.2)
    d = fit.to_dict()
    assert set(d["estimates"]) == {"eta", "mu_inn", "mu_poly"} and len(d["groups"]) == 8


def test_fit_single_key_and_string_free():
    data = _synthetic(P.replace(mu_inn=0.33), sigma=0.05, seed=2)
    fit = fit_params(data, free="mu_inn", params=P)
    assert fit.free == ("mu_inn",)
    assert fit.estimates["mu_inn"] == pytest.approx(0.33, abs=4 * fit.std_errors["mu_inn"])
    assert fit.warnings == ()
    assert fit.rmse_by_direction == {}
    # with a direction column: hysteresis shows as different RMSE while pulling and releasing
    from coast_vision.measurements import Measurements

    sign = np.where(np.arange(data.n) % 2 == 0, 1, -1)
    hyst = Measurements.from_arrays(
        data.x_t_mm, data.x_b_mm, data.x_d_mm, data.kappa_per_m - 0.5 * sign, direction=sign
    )
    fit_h = fit_params(hyst, free="mu_inn", params=P)
    assert set(fit_h.rmse_by_direction) == {"pulling", "releasing"}
    assert fit_h.rmse_by_direction["pulling"] == pytest.approx(0.5, abs=0.1)
    # a derived option can be fitted too: I_out (the elastic term scales with it)
    i0 = section_properties(P).i_out_mm4
    truth = P.replace(i_out_mm4=1.4 * i0)
    fit = fit_params(_synthetic(truth, sigma=0.05, seed=3), free=("i_out_mm4",), params=P)
    assert fit.estimates["i_out_mm4"] == pytest.approx(1.4 * i0, rel=0.02)


def test_fit_warns_when_parameters_are_not_identifiable():
    # one X_d only: eta, mu_inn and mu_poly enter F through two combinations
    data = _synthetic(TRUTH, sigma=0.2, seed=1, x_d=(200.0,))
    fit = fit_params(data, params=P)
    assert any("not separately identifiable" in w for w in fit.warnings)


def test_fit_warns_of_keys_the_data_do_not_fix():
    """Three or more keys whose combination the data do not fix, with no pair past the
    correlation line (six keys on one sweep: eta +- 126 in [1, 1.1], and no warning), and a
    key the data do not depend on at all (only slack points: a standard error of inf, and no
    warning), are said."""
    from coast_vision.measurements import Measurements

    truth = P.replace(mu_inn=0.3, alpha_o_rad=1.2, wound_length_mm=300.0)
    xt, xb, xd, k = sweep_design(truth, n_strokes=15)
    rng = np.random.default_rng(0)
    data = Measurements.from_arrays(xt, xb, xd, k + rng.normal(0.0, 1.0, k.size))
    six = ("eta", "mu_inn", "mu_poly", "alpha_o_rad", "alpha_path_rad", "wound_length_mm")
    fit = fit_params(data, free=six, params=P)
    off = np.abs(fit.correlation[np.triu_indices(6, 1)])
    assert off.max() < 0.95  # the pairs alone say nothing
    together = [w for w in fit.warnings if "identifiable from these data together" in w]
    assert len(together) == 1 and "eta" in together[0] and "mu_inn" not in together[0]
    assert any(w.startswith("eta's standard error") and "whole allowed range" in w
               for w in fit.warnings)
    slack = Measurements.from_arrays(np.zeros(8), np.full(8, 40.0), np.full(8, 200.0),
                                     rng.normal(0.0, 1.0, 8))
    fit = fit_params(slack, free="mu_inn", params=P)
    assert math.isinf(fit.std_errors["mu_inn"])
    assert any(w.startswith("mu_inn is not determined by these data") for w in fit.warnings)


def test_fit_warns_at_a_bound_and_rejects_bad_requests():
    data = _synthetic(P.replace(mu_poly=0.5), sigma=0.1, seed=5)
    fit = fit_params(data, free=("mu_poly",), params=P, bounds={"mu_poly": (0.68, 0.9)})
    assert fit.estimates["mu_poly"] == pytest.approx(0.68)
    assert any("mu_poly ended at its lower bound" in w for w in fit.warnings)
    with pytest.raises(ParamsError, match="unknown model parameter.*mu_pol"):
        fit_params(data, free=("mu_pol",))
    with pytest.raises(ParamsError, match="stroke_model"):
        fit_params(data, free=("stroke_model",))
    with pytest.raises(DataError, match="cannot fit 3 free parameters"):
        fit_params(data.subset(np.arange(3)), params=P)


def test_fit_report_and_params_file(tmp_path):
    data = _synthetic(TRUTH, sigma=0.2, seed=6)
    fit = fit_params(data, params=P)
    paths = write_fit_report(tmp_path / "rep", fit, data)
    assert paths["figure"].stat().st_size > 20000
    rows = paths["groups_csv"].read_text().splitlines()
    assert rows[0] == "x_d_mm,x_b_mm,n,rmse_initial_per_m,rmse_fitted_per_m" and len(rows) == 10
    import json

    js = json.loads(paths["json"].read_text())
    assert js["estimates"]["eta"] == pytest.approx(fit.estimates["eta"])
    write_params_toml(tmp_path / "fitted.toml", fit.params)
    assert load_params(tmp_path / "fitted.toml") == fit.params


def test_weighted_fit_discounts_uncertain_points():
    from coast_vision.measurements import Measurements

    xt, xb, xd, k = sweep_design(TRUTH)
    rng = np.random.default_rng(8)
    kap = k + rng.normal(0.0, 0.1, k.size)
    std = np.full(k.size, 0.1)
    bad = (xd == 250.0) & (xb == 60.0)
    kap[bad] += 3.0  # one group is off by 3 1/m ...
    std[bad] = 100.0  # ... and says it is unreliable
    data = Measurements.from_arrays(xt, xb, xd, kap, kappa_std_per_m=std)
    weighted = fit_params(data, params=P)  # weights used by default when the column is there
    plain = fit_params(data, params=P, weighted=False)
    err_w = abs(weighted.estimates["mu_inn"] - TRUTH.mu_inn)
    err_p = abs(plain.estimates["mu_inn"] - TRUTH.mu_inn)
    assert err_w < 0.01 < err_p
    with pytest.raises(DataError, match="no kappa_std_per_m"):
        fit_params(Measurements.from_arrays(xt, xb, xd, kap), params=P, weighted=True)


def test_an_arc_gentler_than_the_pre_curvature_is_not_told_to_roll_the_wire():
    """Below kappa_pc (> 0) the hint says the tendon cannot hold a gentler bend (it said to
    roll the wire 180 deg, which does not help); below 0 with kappa_pc 0 it still says roll."""
    with pytest.raises(ModelDomainError, match=r"below the pre-curvature kappa_pc = 5.*cannot be "
                                               r"held: plan it as a straight") as ei:
        tendon_stroke(2.0, 40.0, 200.0, P.replace(kappa_pc_per_m=5.0))
    assert "roll the wire" not in str(ei.value)
    with pytest.raises(ModelDomainError, match="roll the wire 180 deg"):
        tendon_stroke(-3.0, 40.0, 200.0, P)
