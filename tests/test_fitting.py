"""Circle and line fits: published oracles, bias and uncertainty sweeps, RANSAC, validation."""

from __future__ import annotations

import math

import numpy as np
import pytest

import coast_vision
from coast_vision.fitting import CIRCLE_METHODS, fit_circle, fit_circle_ransac, fit_line

# shared/design/circle_fit_oracles.md
GANDER = np.array([[1, 7], [2, 6], [5, 8], [7, 7], [9, 5], [3, 7]], dtype=float)
PRATT_FLAT = np.array([[-1, 0], [-0.3, -0.06], [0.3, 0.1], [1, 0]], dtype=float)


@pytest.mark.parametrize(
    "method, cx, cy, r",
    [
        ("pratt", 4.615482, 2.807354, 4.911302),
        ("taubin", 4.613933, 2.795209, 4.879213),
        ("hyper", 4.615482, 2.807354, 4.827575),
        ("geometric", 4.739782, 2.983533, 4.714226),
        ("kasa", 4.742331, 3.835123, 4.108762),
    ],
)
def test_gander_golub_strebel_oracle(method, cx, cy, r):
    f = fit_circle(GANDER, method=method)
    assert f.center_x == pytest.approx(cx, abs=1e-6)
    assert f.center_y == pytest.approx(cy, abs=1e-6)
    assert f.radius == pytest.approx(r, abs=1e-6)
    assert f.n_points == 6


def test_gander_geometric_rms_distance():
    f = fit_circle(GANDER, method="geometric")
    assert f.rms == pytest.approx(0.4523271, abs=1e-7)
    assert f.converged


@pytest.mark.parametrize(
    "method, r, centre",
    [
        ("pratt", 22.18006, (0.4908357, -22.15212)),
        ("taubin", 22.18378, (0.4909211, -22.15598)),
        ("hyper", 22.17979, None),
    ],
)
def test_pratt_flat_arc_algebraic(method, r, centre):
    f = fit_circle(PRATT_FLAT, method=method)
    assert f.radius == pytest.approx(r, abs=1e-5)
    if centre is not None:
        assert f.center_x == pytest.approx(centre[0], abs=1e-6)
        assert f.center_y == pytest.approx(centre[1], abs=1e-5)


def test_pratt_flat_arc_geometric_converges_and_reports_poor_determination():
    start = fit_circle(PRATT_FLAT, method="hyper")
    f = fit_circle(PRATT_FLAT, method="geometric")
    # it must move off the algebraic start (22.18) to the true minimum (about 22.56)
    assert f.radius == pytest.approx(22.56, abs=0.01)
    assert f.center_x == pytest.approx(0.4993, abs=1e-3)
    assert f.center_y == pytest.approx(-22.535, abs=1e-2)
    assert f.rms**2 * 4 == pytest.approx(0.0117353, abs=1e-7)
    assert f.rms**2 * 4 < start.rms**2 * 4
    assert f.converged
    assert not f.well_determined
    assert f.radius_std > 0.5 * f.radius


def test_pratt_flat_arc_kasa_collapses():
    assert fit_circle(PRATT_FLAT, method="kasa").radius == pytest.approx(1.04, abs=0.01)


def _arc(rng, n, span_deg, radius, noise_frac, centre=(300.0, -120.0)):
    t0 = rng.uniform(0, 2 * math.pi)
    t = t0 + np.radians(span_deg) * rng.uniform(0, 1, n)
    p = np.column_stack([centre[0] + radius * np.cos(t), centre[1] + radius * np.sin(t)])
    return p + rng.normal(0.0, noise_frac * radius, p.shape)


@pytest.mark.parametrize("method", ["hyper", "geometric"])
def test_unbiased_at_60_degrees(method):
    rng = np.random.default_rng(1234)
    radius = 100.0
    errs = np.array(
        [
            fit_circle(_arc(rng, 50, 60, radius, 0.01), method=method).radius - radius
            for _ in range(200)
        ]
    )
    se = errs.std(ddof=1) / math.sqrt(errs.size)
    assert abs(errs.mean()) < 3 * se, (errs.mean(), se)


def test_kasa_shrinks_on_short_arcs():
    rng = np.random.default_rng(99)
    radius = 100.0
    errs = np.array(
        [
            fit_circle(_arc(rng, 50, 60, radius, 0.01), method="kasa").radius - radius
            for _ in range(200)
        ]
    )
    se = errs.std(ddof=1) / math.sqrt(errs.size)
    assert errs.mean() < -5 * se


SWEEP = [(span, noise) for span in (10, 30, 60, 120, 240, 360) for noise in (0.001, 0.005, 0.02)]
# Where the noise swamps the arc's sagitta (10 deg at 0.5 % and 2 %: sagitta 0.38 % of R) the
# radius is not determined at all (its scatter exceeds the radius); those cases are checked by
# test_undetermined_short_arc_is_flagged instead.
DETERMINED = [(s, n) for s, n in SWEEP if not (s == 10 and n >= 0.005)]


def _sweep(span, noise, trials=150):
    rng = np.random.default_rng(int(span * 1000 + noise * 1e5))
    return [fit_circle(_arc(rng, 60, span, 100.0, noise)) for _ in range(trials)]


@pytest.mark.parametrize("span, noise", DETERMINED)
def test_uncertainty_matches_observed_scatter(span, noise):
    fits = _sweep(span, noise)
    radius = 100.0
    r = np.array([f.radius for f in fits])
    k = np.array([f.curvature for f in fits])
    # curvature is the quantity that is close to Gaussian on short arcs
    claimed_k = np.median([f.curvature_std for f in fits])
    assert claimed_k == pytest.approx(k.std(ddof=1), rel=0.30)
    if r.std() < 0.2 * radius:  # radius itself near-Gaussian: its standard error must agree too
        claimed_r = np.median([f.radius_std for f in fits])
        assert claimed_r == pytest.approx(r.std(ddof=1), rel=0.30), (claimed_r, r.std(ddof=1))
    # and the curvature is unbiased within what the arc allows
    assert abs(k.mean() - 1 / radius) < 4 * k.std(ddof=1) / math.sqrt(len(fits)) + 1e-5


@pytest.mark.parametrize("noise", [0.005, 0.02])
def test_undetermined_short_arc_is_flagged(noise):
    fits = _sweep(10, noise, trials=50)
    assert np.mean([not f.well_determined for f in fits]) > 0.9


@pytest.mark.parametrize("span", [10, 90, 360])
def test_arc_span_reported(span):
    rng = np.random.default_rng(span)
    t = np.radians(np.linspace(0, span, 200, endpoint=span < 360))
    p = np.column_stack([10 + 5 * np.cos(t), 5 * np.sin(t)]) + rng.normal(0, 1e-3, (200, 2))
    f = fit_circle(p)
    assert f.arc_span_deg == pytest.approx(span, abs=2.5)


def test_ransac_with_30_percent_outliers():
    rng = np.random.default_rng(7)
    t = rng.uniform(0, 1.5 * math.pi, 700)
    good = np.column_stack([250 + 80 * np.cos(t), 140 + 80 * np.sin(t)])
    good += rng.normal(0, 0.5, good.shape)
    bad = rng.uniform(0, 400, (300, 2))
    pts = np.vstack([good, bad])
    perm = rng.permutation(len(pts))
    fit, mask = fit_circle_ransac(pts[perm], threshold=2.0, rng=3)
    truth = np.r_[np.ones(700, bool), np.zeros(300, bool)][perm]
    assert fit.center_x == pytest.approx(250, abs=0.2)
    assert fit.center_y == pytest.approx(140, abs=0.2)
    assert fit.radius == pytest.approx(80, abs=0.2)
    assert (mask & truth).sum() / truth.sum() > 0.98
    assert (mask & ~truth).sum() / (~truth).sum() < 0.1
    # seeded: the same answer again
    fit2, mask2 = fit_circle_ransac(pts[perm], threshold=2.0, rng=3)
    assert fit2 == fit and np.array_equal(mask, mask2)


def test_ransac_band_masks_equal_the_distance_definition():
    """RANSAC's squared-distance band test is |hypot - r| < threshold, circles smaller than the
    threshold (no inner edge) and a point at a circle's centre included."""
    from coast_vision.fitting import _band_masks

    rng = np.random.default_rng(11)
    p = rng.uniform(-50, 50, (2000, 2))
    p[0] = (3.0, -4.0)  # the centre of the last circle below
    cx = np.r_[rng.uniform(-20, 20, 40), 3.0]
    cy = np.r_[rng.uniform(-20, 20, 40), -4.0]
    r = np.r_[rng.uniform(0.5, 60, 36), 1.0, 2.0, 2.5, 0.1, 2.0]  # some below threshold 2
    want = np.abs(np.hypot(p[None, :, 0] - cx[:, None], p[None, :, 1] - cy[:, None])
                  - r[:, None]) < 2.0
    got = _band_masks(p, cx, cy, r, 2.0)
    assert got.shape == (41, 2000) and got.dtype == bool
    np.testing.assert_array_equal(got, want)
    assert not got[-1, 0]  # |0 - 2| < 2 is false: the centre of a circle of radius 2
    assert got[-1].sum() >= 3  # the other points within 4 of that centre


def test_ransac_rejects_bad_threshold():
    with pytest.raises(ValueError, match="threshold"):
        fit_circle_ransac(GANDER, threshold=0)


@pytest.mark.parametrize("method", CIRCLE_METHODS)
def test_nearly_straight_points_give_small_curvature_with_uncertainty(method):
    rng = np.random.default_rng(5)
    x = np.linspace(0, 200, 100)
    p = np.column_stack([x, 0.3 * x + 10]) + rng.normal(0, 0.2, (100, 2))
    f = fit_circle(p, method=method)
    if method == "kasa":
        return  # Kasa's answer on a line is not meaningful; it must only not crash
    assert f.radius > 1e4
    assert f.curvature < 3 * f.curvature_std + 1e-6
    assert math.isfinite(f.curvature_std) and f.curvature_std > 0


@pytest.mark.parametrize("method", CIRCLE_METHODS)
@pytest.mark.parametrize("n", [3, 20, 100])
def test_exactly_collinear_points_are_a_line_not_an_error(method, n):
    """Every method: curvature 0 and rms 0 (Kasa's normal equations were singular, a
    LinAlgError; hyper on three points gave a circle of radius 1.02 through them)."""
    x = np.linspace(0, 10, n)
    f = fit_circle(np.column_stack([x, 3 * x + 7]), method=method)
    assert f.curvature < 1e-12
    assert f.rms < 1e-9


@pytest.mark.parametrize("method", CIRCLE_METHODS)
@pytest.mark.parametrize("n, cx, cy, r", [(3, 0.0, 0.0, 1.0), (3, 250.0, -40.0, 17.0),
                                          (4, 0.0, 0.0, 1.0), (12, 300.0, 200.0, 55.0),
                                          (360, 100.0, -50.0, 5.0)])
def test_points_exactly_on_a_circle_give_that_circle(method, n, cx, cy, r):
    """Three points on a circle (the thin SVD left out the null vector: pratt read r 1.85 for
    1) and evenly spread points round a whole circle, whose centre is their centroid (the
    natural parametrisation's singular point: four points of a square were a TypeError)."""
    t = np.radians(np.arange(n) * 360.0 / n + (0.0 if n > 3 else -30.0)) if n > 3 else \
        np.radians([0.0, 90.0, 180.0])
    f = fit_circle(np.column_stack([cx + r * np.cos(t), cy + r * np.sin(t)]), method=method)
    assert f.radius == pytest.approx(r, rel=1e-9)
    assert (f.center_x, f.center_y) == (pytest.approx(cx, abs=1e-9 * r),
                                        pytest.approx(cy, abs=1e-9 * r))
    assert f.rms < 1e-9 * r and f.converged


@pytest.mark.parametrize("method", CIRCLE_METHODS)
def test_fewer_than_three_distinct_points_are_refused(method):
    """Two points, each repeated: no circle (every method returned one, r 6.47, rms 0)."""
    with pytest.raises(ValueError, match="only 2 distinct positions"):
        fit_circle(np.array([[0.0, 0.0], [1.0, 1.0]] * 20), method=method)


@pytest.mark.parametrize(
    "bad, match",
    [
        (np.zeros((5, 3)), r"\(N, 2\)"),
        (np.zeros(6), r"\(N, 2\)"),
        (np.array([[0.0, 0.0], [1.0, 1.0]]), "at least 3"),
        (np.array([[0.0, 0.0], [1.0, np.nan], [2.0, 0.0]]), "NaN or infinite"),
        (np.array([[0.0, 0.0], [1.0, np.inf], [2.0, 0.0]]), "NaN or infinite"),
        (np.ones((4, 2)), "coincide"),
    ],
)
def test_bad_input_raises_value_error(bad, match):
    with pytest.raises(ValueError, match=match):
        fit_circle(bad)


def test_unknown_method():
    with pytest.raises(ValueError, match="unknown method"):
        fit_circle(GANDER, method="magic")


def test_translation_and_scale_invariance():
    f0 = fit_circle(GANDER)
    f1 = fit_circle(GANDER * 1000.0 + [1e5, -3e4])
    assert f1.radius == pytest.approx(f0.radius * 1000.0, rel=1e-8)
    assert f1.center_x == pytest.approx(f0.center_x * 1000 + 1e5, rel=1e-9)


def test_fit_line():
    rng = np.random.default_rng(0)
    t = np.linspace(-50, 50, 200)
    p = np.column_stack([3 + 0.6 * t, 4 + 0.8 * t]) + rng.normal(0, 0.1, (200, 2))
    line = fit_line(p)
    assert abs(line.direction_x * 0.8 - line.direction_y * 0.6) < 2e-3
    assert line.direction_x > 0  # oriented from the first point to the last
    assert line.rms == pytest.approx(0.1, rel=0.15)
    assert np.abs(line.distances(p)).max() < 0.5


def test_exported_from_package():
    assert coast_vision.fit_circle is fit_circle
    assert coast_vision.fit_circle_ransac is fit_circle_ransac


def test_newton_and_eigen_solvers_agree():
    """The fast scalar Newton path and the 4x4 eigen-solver give the same algebraic circle."""
    from coast_vision import fitting as F

    rng = np.random.default_rng(11)
    for _ in range(300):
        n = int(rng.integers(4, 60))
        t = rng.uniform(0, np.radians(rng.uniform(5, 360)), n)
        p = np.column_stack([np.cos(t), np.sin(t)]) * 50 + rng.normal(
            0, rng.uniform(0.01, 5), (n, 2)
        )
        x, y, _, _ = F._normalise(p)
        z = x * x + y * y
        for m in ("pratt", "taubin", "hyper"):
            a1 = F._algebraic_newton(x, y, z, m)
            a2 = F._generalised_eig_fit(x, y, z, m)
            assert a1 is not None
            a1, a2 = a1 / np.linalg.norm(a1), a2 / np.linalg.norm(a2)
            assert min(np.abs(a1 - a2).max(), np.abs(a1 + a2).max()) < 1e-6


def test_hyper_circle_quick_path_matches_the_full_hyper_fit():
    """The intermediate refits of the robust loops use a centre-and-radius-only Hyper fit; it
    must be the same circle as ``fit_circle(method="hyper")``, and None where that fit has no
    finite circle."""
    from coast_vision.fitting import _hyper_circle

    rng = np.random.default_rng(11)
    a = rng.uniform(0.2, 1.4, 300)
    p = np.c_[12.0 + 80.0 * np.cos(a), -5.0 + 80.0 * np.sin(a)] + rng.normal(0, 0.2, (300, 2))
    full = fit_circle(p, method="hyper")
    cx, cy, r = _hyper_circle(p)
    assert (cx, cy, r) == pytest.approx((full.center_x, full.center_y, full.radius), rel=1e-9)
    assert _hyper_circle(np.zeros((5, 2))) is None  # coincident
    assert _hyper_circle(np.c_[np.arange(6.0), 2.0 * np.arange(6.0)]) is None  # collinear


def test_scalar_cholesky_solve_matches_numpy_and_refuses_indefinite():
    from coast_vision.fitting import _solve_spd3

    rng = np.random.default_rng(21)
    for _ in range(200):
        a = rng.normal(size=(3, 3))
        m = a @ a.T + 1e-3 * np.eye(3)
        g = rng.normal(size=3)
        s = _solve_spd3(m.tolist(), g.tolist())
        assert np.allclose(s, np.linalg.solve(m, g), rtol=1e-8, atol=1e-10)
    assert _solve_spd3([[1.0, 2.0, 0.0], [2.0, 1.0, 0.0], [0.0, 0.0, 1.0]], [1.0, 1.0, 1.0]) is None
    assert _solve_spd3([[0.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], [1.0, 1.0, 1.0]) is None
