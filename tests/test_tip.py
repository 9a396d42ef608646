"""Tests of the bending-tip stage (coast_vision.tip) against the camera renderer's ground truth."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import cv2
import numpy as np
import pytest

from coast_vision.errors import NoWireFound, SettingsError
from coast_vision.settings import settings_from_mapping
from coast_vision.sim import camera
from coast_vision.tip import TipSettings, measure_tip, measure_tip_sequence

# a seeded subset of the accuracy benchmark's space: kappa 2-40 1/m, X_b 20-75 mm,
# mm/px 0.03-0.1, noise, blur, both directions, headings within +-20 deg, ruler, clutter
CASES = [
    dict(
        kappa_per_m=2.0, x_b_mm=20.0, mm_per_px=0.1, seed=11, noise=3.0, blur=1.5, heading_deg=-20.0
    ),
    dict(
        kappa_per_m=4.5,
        x_b_mm=65.0,
        mm_per_px=0.05,
        seed=12,
        direction=-1,
        heading_deg=8.0,
        ruler=True,
    ),
    dict(kappa_per_m=9.0, x_b_mm=35.0, mm_per_px=0.08, seed=13, noise=5.0, blur=2.0, clutter=8),
    dict(kappa_per_m=16.0, x_b_mm=50.0, mm_per_px=0.04, seed=14, direction=-1, heading_deg=-12.0),
    dict(
        kappa_per_m=27.0,
        x_b_mm=75.0,
        mm_per_px=0.06,
        seed=15,
        noise=1.0,
        blur=0.7,
        heading_deg=20.0,
    ),
    dict(kappa_per_m=40.0, x_b_mm=25.0, mm_per_px=0.03, seed=16, direction=-1, noise=4.0),
]


def _measure(case, **kw):
    img, truth = camera.render(**case)
    m = measure_tip(
        img, mm_per_px=case["mm_per_px"], settings=TipSettings(notch_side=truth["notch_side"]), **kw
    )
    return m, truth


@pytest.fixture(scope="module")
def results():
    out = []
    for case in CASES:
        img, truth = camera.render(**case)
        st = TipSettings(notch_side=truth["notch_side"])
        cp = measure_tip(img, mm_per_px=case["mm_per_px"], settings=st)
        xb = measure_tip(
            img, mm_per_px=case["mm_per_px"], settings=st, bending_length_mm=case["x_b_mm"]
        )
        out.append((case, truth, cp, xb))
    return out


def test_curvature_within_the_issue_tolerances(results):
    for key in (2, 3):  # change point, then known bending length
        err = np.array([r[key].kappa_per_m - r[0]["kappa_per_m"] for r in results])
        k = np.array([r[0]["kappa_per_m"] for r in results])
        assert np.all(np.abs(err) <= np.maximum(0.3, 0.03 * k)), err
        assert np.median(np.abs(err) / np.maximum(0.1, 0.01 * k)) <= 1.0, err


def test_uncertainty_covers_the_error(results):
    cover = [
        abs(r[k].kappa_per_m - r[0]["kappa_per_m"]) <= 1.96 * r[k].kappa_std_per_m
        for r in results
        for k in (2, 3)
    ]
    assert sum(cover) >= len(cover) - 1
    stds = [r[2].kappa_std_per_m for r in results]
    assert all(0 < s < 0.1 * r[0]["kappa_per_m"] + 0.1 for s, r in zip(stds, results, strict=True))


def test_junction_tip_and_heading_agree_with_truth(results):
    for case, truth, cp, xb in results:
        scale = 1.0 / case["mm_per_px"]
        assert np.hypot(*(np.array(cp.junction_px) - truth["junction_px"])) < 1.5 * scale  # 1.5 mm
        assert cp.tip_in_view == truth["tip_in_view"]
        if truth["tip_in_view"]:
            assert np.hypot(*(np.array(cp.tip_px) - truth["tip_px"])) < 2.0
            d = (cp.tip_heading_deg - truth["tip_heading_deg"] + 180) % 360 - 180
            assert abs(d) < 1.0
            assert cp.bending_length_mm == pytest.approx(case["x_b_mm"], abs=1.0)
            assert xb.junction_source == "bending-length"
        assert cp.turn == truth["turn"]
        assert cp.radius_mm == pytest.approx(1e3 / case["kappa_per_m"], rel=0.03)
        assert (
            cp.bend_angle_deg == pytest.approx(truth["bend_angle_deg"], rel=0.05, abs=1.0)
            or not truth["tip_in_view"]
        )


def test_sign_follows_the_notch_side():
    case = dict(kappa_per_m=12.0, x_b_mm=40.0, mm_per_px=0.06, seed=21, direction=-1)
    img, truth = camera.render(**case)
    right = measure_tip(img, mm_per_px=0.06, settings=TipSettings(notch_side="right"))
    left = measure_tip(img, mm_per_px=0.06)  # default notch side "left"
    assert right.kappa_per_m == pytest.approx(12.0, rel=0.02)
    assert left.kappa_per_m == pytest.approx(-12.0, rel=0.02)
    assert right.turn == left.turn == "right"


def test_a_straight_wire_gives_zero_within_its_uncertainty():
    m, truth = _measure(
        dict(kappa_per_m=0.0, x_b_mm=50.0, mm_per_px=0.07, seed=22, heading_deg=5.0)
    )
    assert abs(m.kappa_per_m) <= 2 * m.kappa_std_per_m
    assert abs(m.kappa_per_m) < 0.2
    assert m.turn == "straight"
    assert m.junction_source == "whole-wire"  # nothing to split: the whole wire is fitted


def test_precurved_straight_segment_and_bright_polarity():
    m, _ = _measure(
        dict(kappa_per_m=15.0, x_b_mm=45.0, mm_per_px=0.05, seed=23, precurvature_per_m=1.0),
        bending_length_mm=45.0,
    )
    assert m.kappa_per_m == pytest.approx(15.0, abs=0.45)
    img, truth = camera.render(
        kappa_per_m=10.0, x_b_mm=40.0, mm_per_px=0.06, seed=24, polarity="bright"
    )
    mb = measure_tip(img, mm_per_px=0.06, settings=TipSettings(polarity="bright"))
    assert mb.kappa_per_m == pytest.approx(10.0, abs=0.3)


def test_tip_leaving_the_frame():
    m, truth = _measure(
        dict(kappa_per_m=8.0, x_b_mm=75.0, mm_per_px=0.03, seed=25, start_px=(100.0, 700.0))
    )
    assert not truth["tip_in_view"] and not m.tip_in_view
    assert m.kappa_per_m == pytest.approx(8.0, abs=0.24)
    # a known bending length cannot be measured back from a tip out of view: change point
    img, truth = camera.render(
        kappa_per_m=8.0, x_b_mm=75.0, mm_per_px=0.03, seed=25, start_px=(100.0, 700.0)
    )
    mx = measure_tip(img, mm_per_px=0.03, bending_length_mm=75.0)
    assert mx.junction_source == "change-point"
    assert m.warnings == () and "the tip is out of view" in mx.warnings[0]
    x, y = m.tip_px
    # the last fitted point: within the end trim (1.5 diameters) plus a diameter of the border
    assert min(x, y, 1439 - x, 1079 - y) < 3 * 0.48 / 0.03


def test_roi_keeps_full_frame_coordinates():
    case = dict(kappa_per_m=20.0, x_b_mm=30.0, mm_per_px=0.06, seed=26, clutter=10)
    img, truth = camera.render(**case)
    full = measure_tip(img, mm_per_px=0.06)
    xs = [truth["start_px"][0], truth["tip_px"][0], truth["junction_px"][0]]
    ys = [truth["start_px"][1], truth["tip_px"][1], truth["junction_px"][1]]
    roi = (
        int(min(xs)) - 120,
        int(min(ys)) - 120,
        int(max(xs) - min(xs)) + 240,
        int(max(ys) - min(ys)) + 240,
    )
    part = measure_tip(img, mm_per_px=0.06, roi=roi)
    assert part.kappa_per_m == pytest.approx(full.kappa_per_m, abs=0.05)
    assert np.allclose(part.tip_px, full.tip_px, atol=0.5)


def test_no_wire_and_too_short_wire_raise_with_a_message():
    blank = np.full((480, 640), 180, np.uint8)
    with pytest.raises(NoWireFound, match="no wire"):
        measure_tip(blank, mm_per_px=0.05)
    img, _ = camera.render(
        kappa_per_m=10.0,
        x_b_mm=1.5,
        mm_per_px=0.05,
        seed=27,
        straight_length_mm=1.0,
        width=640,
        height=480,
    )
    with pytest.raises(NoWireFound, match="long enough|too short"):
        measure_tip(img, mm_per_px=0.05)
    with pytest.raises(NoWireFound, match="mm_per_px"):
        measure_tip(img, mm_per_px=0.0)


def test_bending_length_longer_than_the_wire_is_said_and_a_bad_one_an_error():
    img, _ = camera.render(kappa_per_m=10.0, x_b_mm=20.0, mm_per_px=0.06, seed=28)
    assert measure_tip(img, mm_per_px=0.06, bending_length_mm=20.0).warnings == ()
    m = measure_tip(img, mm_per_px=0.06, bending_length_mm=500.0)
    # the junction is before the visible base: the whole visible wire is fitted, and said so
    assert m.junction_source == "bending-length"
    (note,) = m.warnings
    assert "500 mm is longer than the wire in view" in note
    assert m.to_dict()["warnings"] == [note]
    (row,) = measure_tip_sequence([img], mm_per_px=0.06, bending_length_mm=500.0)
    assert row.status == "ok" and row.message == note
    for bad in (-1.0, 0.0, math.inf, math.nan):
        with pytest.raises(NoWireFound, match="bending_length_mm must be > 0 and finite"):
            measure_tip(img, mm_per_px=0.06, bending_length_mm=bad)


def test_sequence_keeps_failed_frames_as_rows():
    frames = []
    for i, k in enumerate((5.0, 10.0)):
        img, _ = camera.render(
            kappa_per_m=k, x_b_mm=40.0, mm_per_px=0.08, seed=30 + i, width=800, height=600
        )
        frames.append(img)
    frames.insert(1, np.full((600, 800), 170, np.uint8))
    seen = []
    rows = measure_tip_sequence(frames, mm_per_px=0.08, on_frame=seen.append)
    assert [r.status for r in rows] == ["ok", "error", "ok"]
    assert [r.frame for r in rows] == [0, 1, 2] and len(seen) == 3
    assert "no wire" in rows[1].message and math.isnan(rows[1].kappa_per_m)
    assert rows[2].kappa_per_m == pytest.approx(10.0, abs=0.3)
    d = rows[0].to_dict()
    assert list(d)[:6] == ["frame", "t_s", "kappa_per_m", "kappa_std_per_m", "status", "message"]
    no_scale = measure_tip_sequence(frames[:1])
    assert no_scale[0].status == "error" and "mm_per_px" in no_scale[0].message


def test_settings_from_a_recipe_table_and_result_keys():
    st = settings_from_mapping(TipSettings, {"notch_side": "right", "base_px": [10, 20]})
    assert st.notch_side == "right" and st.base_px == (10, 20)
    with pytest.raises(SettingsError, match="unknown TipSettings key"):
        settings_from_mapping(TipSettings, {"notch": "left"})
    with pytest.raises(SettingsError, match="notch_side"):
        TipSettings(notch_side="up")
    m, _ = _measure(CASES[3])
    keys = {
        "kappa_per_m",
        "radius_mm",
        "kappa_std_per_m",
        "bend_angle_deg",
        "junction_px",
        "tip_px",
        "tip_heading_deg",
        "rms_px",
        "n_points",
        "tip_in_view",
    }
    assert keys <= set(m.to_dict())


def test_colour_and_16_bit_frames_give_the_same_answer():
    img, truth = camera.render(kappa_per_m=12.0, x_b_mm=40.0, mm_per_px=0.06, seed=40)
    gray = measure_tip(img, mm_per_px=0.06).kappa_per_m
    bgr = measure_tip(np.dstack([img] * 3), mm_per_px=0.06).kappa_per_m
    u16 = measure_tip(img.astype(np.uint16) * 257 + 100, mm_per_px=0.06).kappa_per_m
    assert bgr == pytest.approx(gray, abs=1e-9)
    assert u16 == pytest.approx(gray, abs=0.05)
    assert gray == pytest.approx(12.0, abs=0.36)


def test_candidates_are_scored_lazily_in_the_eager_order(monkeypatch):
    """With clutter and a ruler in view, only the candidates that could still be the best are
    traced (one, when the wire is clearly the best); and the lazy order is the order of
    scoring every candidate and sorting."""
    import coast_vision.tip as tip

    img, truth = camera.render(kappa_per_m=3.0, x_b_mm=70.0, mm_per_px=0.1, seed=3, ruler=True,
                               clutter=8)
    calls = []
    orig = tip._longest_path

    def counted(ys, xs):
        calls.append(len(xs))
        return orig(ys, xs)

    monkeypatch.setattr(tip, "_longest_path", counted)
    st = TipSettings(notch_side=truth["notch_side"])
    m = measure_tip(img, mm_per_px=0.1, settings=st)
    assert m.kappa_per_m == pytest.approx(3.0, abs=0.1)
    assert len(calls) == 1
    # the lazy order against an eager one: every bound infinite, so that every skeleton is
    # traced and scored before the first candidate is given
    captured = {}
    orig_bf = tip._best_first

    def capture(skels, *args, **kw):
        captured["args"] = (skels, args, kw)
        return orig_bf(skels, *args, **kw)

    monkeypatch.setattr(tip, "_best_first", capture)
    w_px = st.wire_diameter_mm / 0.1
    lazy = list(tip._detect(img, w_px, st, 0.1))
    skels, args, kw = captured["args"]
    assert len(skels) > 3  # the clutter gives candidates to skip
    eager = list(orig_bf([(math.inf, *sk[1:]) for sk in skels], *args, **kw))
    assert len(lazy) == len(eager) >= 1
    for a, b in zip(lazy, eager, strict=True):
        np.testing.assert_array_equal(a, b)


# frames of benchmarks/tip_stress.py's random sweep (camera.cluttered_sweep, seed 3): a wire
# cut into pieces by blobs lying over it (103, 223), and one whose ends both read as blocked
# (170; test_cli_tip takes it too)
_SWEEP3 = camera.cluttered_sweep(3, 224)
BOTH_ENDS_BLOCKED = _SWEEP3[170]


@pytest.mark.parametrize("case", [_SWEEP3[103], _SWEEP3[223]], ids=["blobs-over", "blob-at-base"])
def test_pieces_cut_by_blobs_are_joined_and_the_sign_holds(case):
    """Blobs over the wire cut its thin-line response into pieces; the tracer took the middle
    (or the clamp-side) piece, and read the sign of kappa wrong (the middle piece's lower end
    looks free, so its upper one, at a blob, was taken for the clamp) or traced the wire only
    up to a blob. Joined across the blobs, the wire runs from the clamp to its tip again."""
    img, truth = camera.render(**case)
    mm = case["mm_per_px"]
    st = TipSettings(notch_side=truth["notch_side"], polarity="dark")
    m = measure_tip(img, mm_per_px=mm, settings=st)
    k = truth["kappa_per_m"]
    assert abs(m.kappa_per_m - k) <= 3 * m.kappa_std_per_m + 0.3
    if truth["tip_in_view"]:
        assert np.hypot(*np.subtract(m.tip_px, truth["tip_px"])) < 3.0 / mm  # 3 mm
    else:  # it runs off the image's left edge: the wire is traced to that edge
        assert not m.tip_in_view and m.tip_px[0] < 30
    assert not any("guessed" in w for w in m.warnings)
    # one piece only (join_gap_mm 0, as before)
    one = measure_tip(img, mm_per_px=mm,
                      settings=TipSettings(notch_side=truth["notch_side"], join_gap_mm=0.0))
    if truth["tip_in_view"]:
        assert one.kappa_per_m * k < 0  # the sign flips
    else:
        assert one.tip_px[0] > 300  # the wire is traced up to the blob only


def test_the_clamp_is_found_along_the_wire_and_to_the_frame_s_edge():
    """The march to the edge follows the wire's last 2 mm, not the first pass's end tangent
    (up to 24 deg off: a clamp 25 mm long in view was missed and the reading warned of a blob
    over the tip), and goes to the frame's edge, not the roi's (a roi cutting a blob over the
    tip made the blob 'run to the edge', and the sign flipped silently)."""
    c = dict(kappa_per_m=12.53, x_b_mm=75.0, mm_per_px=0.0444, seed=101, heading_deg=-13.6,
             start_px=(554.0, 540.0), direction=-1)
    img, tr = camera.render(**c)
    assert not tr["tip_in_view"]
    m = measure_tip(img, mm_per_px=c["mm_per_px"],
                    settings=TipSettings(notch_side=tr["notch_side"]))
    assert m.base_end == "clamp" and m.warnings == ()
    mm = 0.06
    img, tr = camera.render(kappa_per_m=10.0, x_b_mm=30.0, mm_per_px=mm, seed=1, width=960,
                            height=720)
    psi = math.radians(tr["tip_heading_deg"])
    cen = np.array(tr["tip_px"]) + 2 / mm * np.array([math.cos(psi), -math.sin(psi)])
    disc = np.zeros(img.shape, np.uint8)
    cv2.circle(disc, tuple(int(v) for v in cen), int(3 / mm), 255, -1, cv2.LINE_AA)
    cov = cv2.GaussianBlur(disc, (0, 0), 2).astype(np.float32) / 255
    blob = np.clip(img * (1 - cov) + cov * 110, 0, 255).astype(np.uint8)
    st = TipSettings(notch_side=tr["notch_side"])
    for roi in (None, (0, 100, int(cen[0] + 1 / mm), 500)):  # (the roi's edge cuts the blob)
        m = measure_tip(blob, mm_per_px=mm, roi=roi, settings=st)
        assert m.base_end == "clamp"
        assert m.kappa_per_m == pytest.approx(10.0, abs=3 * m.kappa_std_per_m + 0.3)


def test_the_end_whose_blocker_runs_to_the_image_edge_is_the_base():
    """Both ends of this wire run into something (tip_stress seed 4 frame 267: the clamp, and
    clutter over the tip): the clamp's block runs on to the image's edge, the clutter does not.
    Taken by the straighter end, the sign flipped."""
    c = camera.cluttered_sweep(4, 268)[267]
    img, truth = camera.render(**c)
    st = TipSettings(notch_side=truth["notch_side"], polarity=truth["options"]["polarity"])
    m = measure_tip(img, mm_per_px=c["mm_per_px"], settings=st)
    assert m.base_end == "clamp"
    assert m.kappa_per_m == pytest.approx(c["kappa_per_m"], abs=3 * m.kappa_std_per_m + 0.3)


def test_a_guessed_base_end_is_said_and_a_given_one_is_not():
    """A wire whose tip end fades into a bright, graded background and whose base runs into the
    clamp reads both ends as blocked: the straighter end is taken, which here is the tip, and
    the sign flips. That is said in the warnings; with the base given it is right."""
    c = BOTH_ENDS_BLOCKED
    img, truth = camera.render(**c)
    st = TipSettings(notch_side=truth["notch_side"], polarity=truth["options"]["polarity"])
    m = measure_tip(img, mm_per_px=c["mm_per_px"], settings=st)
    said = [w for w in m.warnings if "guessed" in w]
    assert len(said) == 1 and "--base X,Y" in said[0]
    assert m.kappa_per_m * truth["kappa_per_m"] < 0  # the guess was wrong here
    given = TipSettings(notch_side=truth["notch_side"], polarity=truth["options"]["polarity"],
                        base_px=tuple(truth["start_px"]))
    g = measure_tip(img, mm_per_px=c["mm_per_px"], settings=given)
    assert abs(g.kappa_per_m - truth["kappa_per_m"]) <= 3 * g.kappa_std_per_m + 0.3
    assert not any("guessed" in w for w in g.warnings)
    with pytest.raises(SettingsError, match="join_gap_mm"):
        TipSettings(join_gap_mm=-1.0)


def _line_beyond_tip(kappa, along_mm, lat_mm, len_mm, turn_deg=0.0, mm=0.08):
    """A frame with a dark straight line (as wide as the wire) drawn near its free tip:
    ``along_mm`` past the tip along its heading (turned by ``turn_deg``), ``lat_mm`` aside."""
    img, tr = camera.render(kappa_per_m=kappa, x_b_mm=30, mm_per_px=mm, seed=5,
                            heading_deg=20.0, width=960, height=720)
    h = math.radians(tr["tip_heading_deg"] + turn_deg)
    t = np.array([math.cos(h), -math.sin(h)])
    p0 = np.array(tr["tip_px"]) + (t * along_mm + np.array([-t[1], t[0]]) * lat_mm) / mm
    p1 = p0 + t * len_mm / mm
    canvas = np.zeros(img.shape, np.uint8)
    cv2.line(canvas, tuple(int(v) for v in p0), tuple(int(v) for v in p1), 255,
             max(1, round(0.48 / mm)), cv2.LINE_AA)
    cov = canvas.astype(np.float32) / 255
    return np.clip(img * (1 - cov) + cov * 70, 0, 255).astype(np.uint8), tr


@pytest.mark.parametrize("kappa, along, lat, turn", [
    (5.0, 8.0, 0.0, 0.0),   # a line 8 mm beyond a free tip, straight on
    (10.0, 6.0, 0.0, -3.0),  # ... 6 mm beyond, turned to continue the bend
    (5.0, 0.0, 1.2, 0.0),   # a parallel line 1.2 mm beside the tip
])
def test_a_line_beyond_or_beside_a_free_tip_is_not_joined(kappa, along, lat, turn):
    """Only a gap over something unlike the background is bridged, only ahead of the end:
    joined, such lines moved the tip 8-14 mm and read 4.4 for 5 or 2.0 for 5, silently."""
    img, tr = _line_beyond_tip(kappa, along, lat, 10.0, turn)
    st = TipSettings(notch_side=tr["notch_side"])
    m = measure_tip(img, mm_per_px=0.08, settings=st)
    assert m.kappa_per_m == pytest.approx(kappa, abs=3 * m.kappa_std_per_m + 0.3)
    assert np.hypot(*np.subtract(m.tip_px, tr["tip_px"])) * 0.08 < 0.5  # mm
    assert m.base_end == "clamp" and m.warnings == ()


def test_base_end_says_which_rule_told_the_base():
    """The clamp with a free tip; the clamp, 2 mm of it in view, with the tip beyond the
    image; a free tip with the clamp beyond it; a given base point; and a blob over the tip
    with the clamp beyond the image, which is not told from a short clamp in view with the
    tip beyond it: the blob is taken for the base, the sign flips, and that is said."""
    img, tr = _sample("tip_k10_xb50")
    assert measure_tip(img, mm_per_px=tr["mm_per_px"]).base_end == "clamp"
    img, tr = camera.render(kappa_per_m=15.0, x_b_mm=75.0, mm_per_px=0.03, seed=6,
                            heading_deg=-15.0, start_px=(60.0, 700.0))
    assert not tr["tip_in_view"]
    m = measure_tip(img, mm_per_px=0.03)
    assert m.base_end == "clamp" and m.warnings == ()
    img, tr = camera.render(kappa_per_m=30.0, x_b_mm=30.0, mm_per_px=0.08, seed=5,
                            start_px=(-60.0, 400.0), heading_deg=0.0, width=960, height=720)
    m = measure_tip(img, mm_per_px=0.08)
    assert m.base_end == "view" and m.kappa_per_m == pytest.approx(30.0, abs=0.5)
    given = TipSettings(base_px=(0.0, 400.0))
    m = measure_tip(img, mm_per_px=0.08, settings=given)
    assert m.base_end == "given" and m.to_dict()["base_end"] == "given"
    disc = np.zeros(img.shape, np.uint8)
    cv2.circle(disc, tuple(int(v) for v in tr["tip_px"]), int(1.5 / 0.08), 255, -1, cv2.LINE_AA)
    cov = cv2.GaussianBlur(disc, (0, 0), 2).astype(np.float32) / 255
    blob = np.clip(img * (1 - cov) + cov * 110, 0, 255).astype(np.uint8)
    m = measure_tip(blob, mm_per_px=0.08)
    assert m.base_end == "blocked" and m.kappa_per_m < 0
    said = [w for w in m.warnings if "blob over the tip" in w]
    assert len(said) == 1 and "--base X,Y" in said[0]
    m = measure_tip(blob, mm_per_px=0.08, settings=given)
    assert m.kappa_per_m == pytest.approx(30.0, abs=3 * m.kappa_std_per_m + 0.5)


def test_a_gentle_bend_without_a_junction_found_is_said():
    """A 6 deg bend over 14 mm behind a straight part, tip in view (tip_stress seed 3 frame
    121): no change point is significant, the whole wire is fitted and reads low. That is
    said; with the bending length given it reads right."""
    c = camera.cluttered_sweep(3, 122)[121]
    img, truth = camera.render(**c)
    st = TipSettings(notch_side=truth["notch_side"], polarity=truth["options"]["polarity"])
    m = measure_tip(img, mm_per_px=c["mm_per_px"], settings=st)
    assert m.junction_source == "whole-wire" and m.tip_in_view
    assert abs(m.kappa_per_m - c["kappa_per_m"]) > 3 * m.kappa_std_per_m + 0.3
    said = [w for w in m.warnings if "no junction was found" in w]
    assert len(said) == 1 and "--bending-length" in said[0]
    g = measure_tip(img, mm_per_px=c["mm_per_px"], bending_length_mm=c["x_b_mm"], settings=st)
    assert g.kappa_per_m == pytest.approx(c["kappa_per_m"], abs=3 * g.kappa_std_per_m + 0.3)
    # a straight wire fitted whole is right, and says nothing
    img, truth = _sample("tip_straight_xb50")
    m = measure_tip(img, mm_per_px=truth["mm_per_px"])
    assert m.junction_source == "whole-wire" and m.warnings == ()


def test_a_bend_beyond_the_image_is_said():
    """The wire runs off the image before its junction: the visible wire is straight and reads
    about 0 for a 40 1/m bend. That cannot be measured, but it is said; with the bend in view
    the same wire reads right and says nothing."""
    kw = dict(kappa_per_m=40.0, x_b_mm=30.0, mm_per_px=0.05, seed=11, start_px=(200.0, 540.0),
              heading_deg=0.0)
    img, truth = camera.render(straight_length_mm=80.0, **kw)  # junction at x = 1800 px
    assert not truth["tip_in_view"] and truth["junction_px"][0] > img.shape[1]
    m = measure_tip(img, mm_per_px=0.05)
    assert abs(m.kappa_per_m) < 0.1 and m.junction_source == "whole-wire"
    said = [w for w in m.warnings if "frame the tip" in w]
    assert len(said) == 1 and "runs off the image" in said[0]
    img, truth = camera.render(straight_length_mm=20.0, **kw)
    m = measure_tip(img, mm_per_px=0.05)
    assert m.kappa_per_m == pytest.approx(40.0, abs=3 * m.kappa_std_per_m + 0.3)
    assert m.warnings == ()


def test_station_step_grows_with_the_wire_width():
    st = TipSettings()
    assert st.station_step(0.1) == 1.0  # a 4.8 px wire: 1 px stations
    assert st.station_step(0.03) == pytest.approx(0.15 * 0.48 / 0.03)  # 16 px wire: 2.4 px
    assert TipSettings(station_step_diameters=0.0).station_step(0.03) == 1.0
    with pytest.raises(SettingsError, match="station_step_diameters"):
        TipSettings(station_step_diameters=-1.0)
    with pytest.raises(SettingsError, match="base_px"):
        TipSettings(base_px=(1.0, 2.0, 3.0))


SAMPLES = Path(__file__).resolve().parents[1] / "sample_images" / "camera"


def _sample(name):
    truth = json.loads((SAMPLES / f"{name}.json").read_text())
    return cv2.imread(str(SAMPLES / f"{name}.png"), cv2.IMREAD_GRAYSCALE), truth


@pytest.mark.parametrize("name", ["tip_k10_xb50", "tip_k40_xb30_clutter"])
def test_the_wrong_polarity_is_refused_not_measured(name):
    """An inverted frame read as a dark wire gave kappa -9.09 for +10 (tip_k10_xb50) and 0.43
    for 40 (tip_k40_xb30_clutter), with no error: the line found was the gap between the wire
    and its shadow. The real wire, of the other polarity, outscores it: NoWireFound, saying
    which polarity to try; with that polarity the truth is measured."""
    img, truth = _sample(name)
    mm = truth["mm_per_px"]
    for frame, asked, other in ((255 - img, "dark", "bright"), (img, "bright", "dark")):
        with pytest.raises(NoWireFound, match=rf"the wire looks {other}, not {asked}.*"
                                              rf"try polarity='{other}' \(--polarity {other}\)"):
            measure_tip(frame, mm_per_px=mm, settings=TipSettings(polarity=asked))
    m = measure_tip(255 - img, mm_per_px=mm, settings=TipSettings(polarity="bright"))
    assert m.kappa_per_m == pytest.approx(truth["kappa_per_m"], abs=0.3)


def test_a_bright_wire_read_as_dark_is_refused_not_its_shadow_measured():
    """A rendered bright wire read as dark (a benchmark frame's conditions): its dark shadow,
    2 mm off, was the line found (kappa -0.08 for 28.8, rms 0.5 px)."""
    case = dict(kappa_per_m=28.765, x_b_mm=65.231, mm_per_px=0.064, seed=15, noise=1.546,
                blur=1.723, direction=-1, heading_deg=16.941, clutter=8, polarity="bright")
    img, truth = camera.render(**case)
    with pytest.raises(NoWireFound, match="the wire looks bright, not dark"):
        measure_tip(img, mm_per_px=0.064)
    st = TipSettings(polarity="bright", notch_side=truth["notch_side"])
    assert measure_tip(img, mm_per_px=0.064, settings=st).kappa_per_m == pytest.approx(
        28.765, rel=0.03)


def test_too_short_messages_say_what_was_measured():
    """The inverted ruler sample said 'the longest thin dark line is 9.2 mm, at least 5 mm is
    needed' (a skeleton-size bound of a line along the image border, which is never taken);
    bending_length_mm=0.001 said it was 'longer than the visible wire'."""
    img, truth = _sample("tip_k3_xb60_ruler")
    with pytest.raises(NoWireFound) as exc:
        measure_tip(255 - img, mm_per_px=truth["mm_per_px"])
    msg = str(exc.value)
    seen = float(re.search(r"the longest thin dark line is ([\d.]+) mm long", msg).group(1))
    assert seen < 5.0 and "at least 5 mm is needed" in msg
    assert re.search(r"a ([\d.]+) mm one runs along the image border", msg)
    assert "check the polarity (is the wire bright?)" in msg
    img, truth = _sample("tip_k10_xb50")
    with pytest.raises(NoWireFound, match=r"bending_length_mm=0.001 puts the junction so close "
                                          r"to the tip .* about [\d.]+ mm of bending length"):
        measure_tip(img, mm_per_px=0.06, bending_length_mm=0.001)


def test_a_bad_roi_is_a_roi_error_and_a_frame_that_is_no_array_an_error_row():
    """A NaN roi was 'cannot convert float NaN to integer', three values an unpack ValueError,
    one off the frame a NoWireFound; measure_tip_sequence([img, None]) an AttributeError."""
    from coast_vision.errors import RoiError

    img, _ = camera.render(kappa_per_m=10.0, x_b_mm=30.0, mm_per_px=0.08, seed=31, width=800,
                           height=600)
    for bad in ((0, 0, math.nan, 100), (0, 0, 100), (0, 0, -5, 100), "0,0,9,9", 7):
        with pytest.raises(RoiError, match="roi must be four finite numbers|must be > 0"):
            measure_tip(img, mm_per_px=0.08, roi=bad)
        with pytest.raises(RoiError):
            measure_tip_sequence([img], mm_per_px=0.08, roi=bad)
    with pytest.raises(RoiError, match="leaves less than 16 x 16 pixels of the 800 x 600"):
        measure_tip(img, mm_per_px=0.08, roi=(2000, 0, 100, 100))
    rows = measure_tip_sequence([img, None, "frame.png"], mm_per_px=0.08)
    assert [r.status for r in rows] == ["ok", "error", "error"]
    assert rows[0].kappa_per_m == pytest.approx(10.0, abs=0.3)
    assert "expected an image array (grey or colour), got NoneType" in rows[1].message
    assert "got str" in rows[2].message
    with pytest.raises(NoWireFound, match="got NoneType"):
        measure_tip(None, mm_per_px=0.08)


def test_roi_box_is_the_rectangle_measure_tip_analyses():
    from coast_vision.errors import RoiError
    from coast_vision.tip import roi_box

    assert roi_box((10, 20, 30, 40), (100, 200)) == (10, 20, 40, 60)
    assert roi_box((-5, 90, 300, 300), (120, 200, 3)) == (0, 90, 200, 120)  # clipped
    for bad in ((5000, 5000, 100, 100), (190, 0, 100, 100), (0, 0, 0, 50), (1, 2, 3)):
        with pytest.raises(RoiError):
            roi_box(bad, (100, 200))
    # the same test measure_tip applies: what roi_box refuses, it refuses
    img = np.zeros((100, 200), np.uint8)
    with pytest.raises(RoiError, match="16 x 16"):
        measure_tip(img, mm_per_px=0.1, roi=(190, 0, 100, 100))


def test_a_wire_narrower_than_its_diameter_allows_says_the_spacing_is_off():
    """The sample read at half its pixel spacing: twice the curvature, and a warning that
    the wire measures half the width its diameter gives (it said nothing); at its own
    spacing no warning."""
    from coast_vision.sample_images import sample_path

    img = cv2.imread(str(sample_path("camera", "tip_k10_xb50.png")), cv2.IMREAD_GRAYSCALE)
    right = measure_tip(img, mm_per_px=0.06)
    assert not any("measures" in w for w in right.warnings)
    half = measure_tip(img, mm_per_px=0.03)
    assert half.kappa_per_m == pytest.approx(2 * right.kappa_per_m, rel=0.01)
    (w,) = [w for w in half.warnings if "measures" in w]
    assert "0.51 times the 16.0 px its 0.48 mm diameter gives at 0.03 mm/px" in w
