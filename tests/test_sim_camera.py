"""Tests of the top-view camera renderer and the checkerboard renderer (coast_vision.sim.camera)."""

from __future__ import annotations

import json
import math

import cv2
import numpy as np
import pytest

from coast_vision.sim import camera


def test_default_frame_is_1440_by_1080_uint8_and_seeded():
    a, ta = camera.render(kappa_per_m=10.0, x_b_mm=40.0, mm_per_px=0.06, seed=3)
    b, _ = camera.render(kappa_per_m=10.0, x_b_mm=40.0, mm_per_px=0.06, seed=3)
    c, _ = camera.render(kappa_per_m=10.0, x_b_mm=40.0, mm_per_px=0.06, seed=4)
    assert a.shape == (1080, 1440) and a.dtype == np.uint8
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)
    json.dumps(ta)  # the truth is plain JSON


@pytest.mark.parametrize(
    "kappa,direction,heading", [(20.0, 1, 0.0), (35.0, -1, 15.0), (5.0, 1, -20.0)]
)
def test_truth_geometry_is_a_straight_run_then_a_circular_arc(kappa, direction, heading):
    mmpp = 0.05
    _, t = camera.render(
        kappa_per_m=kappa,
        x_b_mm=30.0,
        mm_per_px=mmpp,
        seed=0,
        heading_deg=heading,
        direction=direction,
        straight_length_mm=10.0,
        start_px=(100.0, 540.0),
    )
    start, junc, tip = (np.array(t[k]) for k in ("start_px", "junction_px", "tip_px"))
    # the straight run: 10 mm along the heading (screen angle, y down)
    d = np.array([math.cos(math.radians(heading)), -math.sin(math.radians(heading))])
    assert np.allclose(junc - start, d * 10.0 / mmpp, atol=1e-6)
    # the arc: chord = 2 R sin(theta / 2), end heading = heading + direction * theta
    theta = kappa * 1e-3 * 30.0
    chord = 2 * (1e3 / kappa) * math.sin(theta / 2) / mmpp
    assert np.hypot(*(tip - junc)) == pytest.approx(chord, rel=1e-9)
    expect = heading + direction * math.degrees(theta)
    diff = (t["tip_heading_deg"] - expect + 180) % 360 - 180
    assert abs(diff) < 1e-6
    assert t["turn"] == ("left" if direction == 1 else "right")
    assert t["notch_side"] == ("left" if direction == 1 else "right")


def test_wire_is_drawn_dark_along_the_truth_and_the_tip_can_leave_the_frame():
    img, t = camera.render(
        kappa_per_m=10.0,
        x_b_mm=40.0,
        mm_per_px=0.05,
        seed=1,
        noise=0.0,
        shadow=0.0,
        specular=0.0,
        lighting=0.0,
        start_px=(200.0, 500.0),
    )
    line = camera.centreline_px(
        kappa_per_m=10.0, x_b_mm=40.0, mm_per_px=0.05, start_px=(200.0, 500.0)
    )
    sel = (line["s_mm"] > 1.0) & (line["s_mm"] < line["s_mm"][-1] - 0.2)
    xs = np.round(line["x"][sel]).astype(int)
    ys = np.round(line["y"][sel]).astype(int)
    assert img[ys, xs].max() < 110  # wire about 62, background 190
    assert np.median(img[ys - 30, xs]) > 170  # 1.5 mm beside it
    assert t["tip_in_view"]
    _, t2 = camera.render(
        kappa_per_m=2.0, x_b_mm=75.0, mm_per_px=0.03, seed=1, start_px=(100.0, 540.0)
    )
    assert not t2["tip_in_view"]


def test_unknown_option_is_refused():
    with pytest.raises(TypeError, match="unknown render option"):
        camera.render(kappa_per_m=1.0, x_b_mm=20.0, mm_per_px=0.05, seed=0, glare=1)


def test_checkerboard_corners_match_opencv_detection():
    img, t = camera.render_checkerboard(rvec=(0.2, -0.15, 0.05), seed=2)
    ok, corners = cv2.findChessboardCorners(img, tuple(t["pattern"]))
    assert ok
    corners = cv2.cornerSubPix(
        img,
        corners,
        (5, 5),
        (-1, -1),
        (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_MAX_ITER, 50, 1e-3),
    )
    found = corners.reshape(-1, 2)
    truth = np.array(t["corners_px"])
    if np.hypot(*(found[0] - truth[0])) > np.hypot(*(found[0] - truth[-1])):
        found = found[::-1]  # OpenCV may start from the opposite corner
    err = np.hypot(*(found - truth).T)
    assert np.median(err) < 0.1 and err.max() < 0.3


def test_write_samples_writes_frames_truth_and_ramp(tmp_path, monkeypatch):
    monkeypatch.setattr(camera, "SAMPLE_FRAMES", camera.SAMPLE_FRAMES[:1])
    monkeypatch.setattr(camera, "RAMP", {**camera.RAMP, "n_frames": 3})
    files = camera.write_samples(tmp_path)
    names = {p.relative_to(tmp_path).as_posix() for p in files}
    first = camera.SAMPLE_FRAMES[0]["name"]
    assert {
        f"{first}.png",
        f"{first}.json",
        "ramp/truth.csv",
        "ramp/truth.json",
        "ramp/frame_000.png",
        "ramp/frame_002.png",
    } <= names
    truth = json.loads((tmp_path / f"{first}.json").read_text())
    assert truth["kappa_per_m"] == camera.SAMPLE_FRAMES[0]["kappa_per_m"]
    rows = (tmp_path / "ramp" / "truth.csv").read_text().splitlines()
    assert rows[0].startswith("frame,t_s,x_t_mm") and len(rows) == 4
