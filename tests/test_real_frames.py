"""The wall stage on the real XA phantom frames (skipped when shared/real_images is absent).

The ROIs and settings are the ones of ``benchmarks/real_frames.py`` (loaded from it, so the
benchmark and the test cannot drift apart).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from coast_vision.frames import read_frames
from coast_vision.settings import settings_from_mapping
from coast_vision.walls import WallSettings

ROOT = Path(__file__).resolve().parents[1]
REAL = Path(os.environ.get("COAST_REAL_IMAGES", ROOT.parent / "shared" / "real_images"))
FOLDER = REAL / "xa_phantom_vukicevic2018"
pytestmark = pytest.mark.skipif(not FOLDER.is_dir(), reason="real XA frames not available")


@pytest.fixture(scope="module")
def bench(load_benchmark):
    return load_benchmark("real_frames")


def _run(bench, name):
    settings = settings_from_mapping(WallSettings, bench.TUBE_SETTINGS)
    frames = list(read_frames(FOLDER / f"{name}.dcm"))
    return bench.run_file(frames, bench.ROIS[name], settings), frames


def test_im8_every_frame_and_delta_cv_within_one_percent(bench):
    rows, frames = _run(bench, "IM8")
    assert len(rows) == 8
    errors = [err for _, e, err in rows if e is None]
    assert not errors, errors
    d = np.array([e.delta_mm for _, e, _ in rows])
    assert d.std(ddof=1) / d.mean() <= 0.01
    # the same turn and a consistent bend in every frame
    assert {e.turn for _, e, _ in rows} == {"right"}
    th = np.array([e.theta_deg for _, e, _ in rows])
    assert th.std(ddof=1) < 3.0
    # the tube leaves its bend along an exit straight inside the ROI: theta is read there
    assert not any(e.bend_cut for _, e, _ in rows)


def test_im6_every_frame_and_delta_cv_within_one_percent(bench):
    """IM6 meets the 1 % CV target at its ROI with the tube recipe, but only just (0.93 %; the
    same box shifted or grown by 5 px mostly gives 1.0-1.7 %, see docs/real_frames.md): every
    frame gives a result, the same turn, and no delta strays from the others."""
    rows, _ = _run(bench, "IM6")
    assert len(rows) == 9
    errors = [err for _, e, err in rows if e is None]
    assert not errors, errors
    d = np.array([e.delta_mm for _, e, _ in rows])
    assert np.all(np.abs(d - np.median(d)) < 0.05 * np.median(d))
    assert d.std(ddof=1) / d.mean() <= 0.01
    assert {e.turn for _, e, _ in rows} == {"left"}
    # the hook runs off the ROI's lower edge before it straightens out: theta is a lower bound,
    # and every frame says so, with no exit straight seen (frame 8's last 5 and 9 edge points
    # at that edge, on the walls' circles, were read as short exits: theta 69.1 +- 1.3 deg
    # from their directions, "exit seen" beside "cut before any exit straight"; as the bend's
    # last points 75.9 +- 6.5, within the other frames' 73-78)
    assert all(e.bend_cut and not e.exit_seen for _, e, _ in rows)
    th = np.array([e.theta_deg for _, e, _ in rows])
    assert th.min() > 72.0 and th.max() - th.min() < 6.0


def test_short_exits_read_as_the_bends_end_are_kept_on_the_strict_cut_test_only(bench):
    """IM6 frame 6 in a neighbouring ROI (30, 125, 160, 255): its walls end in short exits at
    68 deg, which the stage also reads as the bend's last points. That second reading is kept
    only when each wall's circle leaves the view near its arc's end; with the test for a wall
    that leaves the view at a slant also made there, it read delta 15.8 mm, where this ROI's
    other frames read 11.6-11.9. The frame raises, as before that test."""
    from coast_vision.errors import NoVesselFound
    from coast_vision.walls import extract_path

    settings = settings_from_mapping(WallSettings, bench.TUBE_SETTINGS)
    frames = list(read_frames(FOLDER / "IM6.dcm", frames=[5, 6]))
    e = extract_path(frames[0].image, mm_per_px=frames[0].mm_per_px, roi=(30, 125, 160, 255),
                     settings=settings)
    assert e.bend_cut and 11.5 < e.delta_mm < 12.0
    with pytest.raises(NoVesselFound, match="runs on along the same circle"):
        extract_path(frames[1].image, mm_per_px=frames[1].mm_per_px, roi=(30, 125, 160, 255),
                     settings=settings)


def test_a_whole_tree_phantom_frame_says_to_give_an_roi():
    """Without an ROI the frame holds a tree of tubes; the walls paired do not belong to one
    bend, and the error says what to give (an ROI around one bend, or a start point)."""
    from coast_vision.errors import NoVesselFound
    from coast_vision.walls import extract_path

    fr = next(iter(read_frames(FOLDER / "IM8.dcm", frames=[3])))
    with pytest.raises(NoVesselFound, match=r"give --roi around one vessel's bend"):
        extract_path(fr.image, mm_per_px=fr.mm_per_px)


def test_the_documented_batch_command_gives_the_im8_figure(tmp_path, bench):
    """docs/real_frames.md's `coast batch IM8.dcm --roi ... --settings tube_phantom`: every
    frame ok and the summary's delta CV within 1 % (the benchmark's figure, from the CLI)."""
    import json

    from click.testing import CliRunner

    from coast_vision.cli.main import cli

    roi = ",".join(str(v) for v in bench.ROIS["IM8"])
    r = CliRunner().invoke(cli, ["batch", str(FOLDER / "IM8.dcm"), "--out", str(tmp_path / "o"),
                                 "--roi", roi, "--settings", "tube_phantom", "--quiet",
                                 "--no-overlays"])
    assert r.exit_code == 0, r.output
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    (src,) = s["sources"].values()
    assert s["ok"] == 8 and s["errors"] == 0
    assert src["delta_cv_percent"] <= 1.0
