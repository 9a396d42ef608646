"""Tests of coast_vision.plots.planner.draw_plan_on_frame: the plan drawn on a frame."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from coast_vision import model
from coast_vision.planner import Path, path_to_pixels, plan_ftl, simulate_plan
from coast_vision.plots.planner import _CONFORMING, _FREE, _PLANNED, _dashes, draw_plan_on_frame

MAGENTA = (255, 0, 255)  # the walls overlay's centreline (coast_vision.plots.walls._CENTRE)
START = (300.0, 560.0)
DIRECTION = (0.0, -1.0)  # up the screen
MM = 0.35


@pytest.fixture(scope="module")
def seed_plan():
    plan = plan_ftl(Path.from_params(40.0, 159.6, 40.45, "left"), model.load_mechanism())
    sims = {b: simulate_plan(plan, body=b) for b in ("conforming", "free")}
    return plan, sims


def _centreline_px(plan, n=400):
    x, y, _ = plan.path.sample(np.linspace(0.0, plan.path.length_mm, n))
    return path_to_pixels(x, y, start_px=START, direction=DIRECTION, mm_per_px=MM)


def _near(img, color, tol=40):
    return np.all(np.abs(img.astype(int) - np.array(color)) <= tol, axis=-1)


def test_every_line_shows_where_a_good_plan_makes_them_coincide(seed_plan):
    """The walls' 2 px magenta centreline under the plan (as render_overlay draws it) and the
    planned centreline, the conforming tip and (on the straight) the free tip all lie on one
    line: each of the four colours is still seen along it. Drawn solid on top of each other
    (before), the top one hid the rest: no magenta and no cyan pixel on the path."""
    plan, sims = seed_plan
    base = np.full((640, 640, 3), 40, np.uint8)
    line = _centreline_px(plan)
    cv2.polylines(base, [np.round(line).astype(np.int32)], False, MAGENTA, 2, cv2.LINE_AA)
    out = draw_plan_on_frame(base, plan, start_px=START, direction=DIRECTION, mm_per_px=MM,
                             sims=sims)
    # pixels within 1 px of the centreline: the magenta line, the tips' dashes
    mask = np.zeros(out.shape[:2], np.uint8)
    cv2.polylines(mask, [np.round(line).astype(np.int32)], False, 255, 3)
    on = out[mask > 0]
    n = len(on)
    for color, least in ((MAGENTA, 0.15), (_CONFORMING, 0.15), (_FREE, 0.05)):
        share = _near(on[None], color)[0].mean()
        assert share >= least, (color, share, n)
    # the planned centreline: a band beside it, on both sides
    d = np.array(DIRECTION)
    side = np.array([d[1], -d[0]])
    for sgn in (1, -1):
        q = np.round(np.array(START) + d * 40 + sgn * side * 3.5).astype(int)
        b, g, r = (int(v) for v in out[q[1], q[0]])
        assert b > 120 and g > 120 and r < 80, (sgn, (b, g, r))  # cyan over the gray


def test_origin_offset_and_scale_place_the_plan(seed_plan):
    """On a zoomed, scaled-up overlay (origin_px, px_scale) the plan lands where the same
    drawing on the whole frame is, moved and scaled: frame pixel p at ((p - origin) + 0.5) * k
    - 0.5, the start dot there."""
    plan, sims = seed_plan
    origin, k = (120, 100), 3
    h, w = 480, 200  # frame pixels 120..320 x 100..580
    base = np.zeros((h * k, w * k, 3), np.uint8)
    out = draw_plan_on_frame(base, plan, start_px=START, direction=DIRECTION, mm_per_px=MM,
                             px_scale=k, origin_px=origin)
    sx, sy = ((np.array(START) - origin) + 0.5) * k - 0.5
    assert tuple(int(v) for v in out[int(round(sy)), int(round(sx))]) == _PLANNED
    # the end of the path, 40.45 deg round the bend: inside the band drawn there
    end = _centreline_px(plan)[-1]
    ex, ey = ((end - origin) + 0.5) * k - 0.5
    assert 0 <= ex < w * k and 0 <= ey < h * k
    win = out[int(ey) - 12: int(ey) + 13, int(ex) - 12: int(ex) + 13]
    assert _near(win, tuple(int(0.55 * c) for c in _PLANNED), tol=30).any()
    # without the offset the start is drawn 360 px right and 300 px down of that
    plain = draw_plan_on_frame(base, plan, start_px=START, direction=DIRECTION, mm_per_px=MM,
                               px_scale=k)
    assert tuple(int(v) for v in plain[int(round(sy)), int(round(sx))]) != _PLANNED


def test_dashes_cut_a_polyline_into_its_pattern():
    pts = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 20.0]])  # 30 long
    pieces = _dashes(pts, 4.0, 6.0)
    assert [tuple(p[0]) for p in pieces] == [(0.0, 0.0), (10.0, 0.0), (10.0, 10.0)]
    assert [tuple(p[-1]) for p in pieces] == [(4.0, 0.0), (10.0, 4.0), (10.0, 14.0)]
    # a phase shifts the pattern back: the first dash is the rest of one that began earlier
    shifted = _dashes(pts, 4.0, 6.0, phase=8.0)
    assert tuple(shifted[0][0]) == (2.0, 0.0) and tuple(shifted[0][-1]) == (6.0, 0.0)


def test_a_plan_of_a_cut_bend_says_so_on_its_figure():
    """theta_lower_bound: the last arc's angle in the path panel's title reads "≥", and the
    panel says in red that the plan covers only the part in view; not without it."""
    from coast_vision.model import load_mechanism
    from coast_vision.planner import Path, plan_ftl
    from coast_vision.plots.planner import plot_plan

    plan = plan_ftl(Path.from_params(30.0, 120.0, 20.0, "left"), load_mechanism())
    for cut in (False, True):
        fig = plot_plan(plan, theta_lower_bound=cut)
        texts = [t.get_text() for ax in fig.axes for t in (ax.title, *ax.texts)]
        assert any("arc R120.0 ≥20.00°" in t for t in texts) == cut
        assert any("theta is a lower bound" in t for t in texts) == cut
        assert any("arc R120.0" in t for t in texts)
