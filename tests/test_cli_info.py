"""Tests of ``coast info`` (CliRunner and the installed executable) and of the installed package
finding its package data."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
from click.testing import CliRunner
from pydicom.dataset import Dataset, FileMetaDataset
from pydicom.uid import ExplicitVRLittleEndian, XRayAngiographicImageStorage, generate_uid

from coast_vision.cli.main import cli

KEYS = [
    "frames",
    "width",
    "height",
    "dtype",
    "mm_per_px",
    "mm_per_px_source",
    "frame_time_s",
    "modality",
]
ISO = "ImagerPixelSpacing/EstimatedRadiographicMagnificationFactor"


def xa_dicom(path: Path, n: int = 4, rows: int = 30, cols: int = 44) -> Path:
    """A small uncompressed 16-bit XA multi-frame with isocentre spacing 0.4/1.25 = 0.32 mm."""
    rng = np.random.default_rng(0)
    px = rng.integers(0, 4096, (n, rows, cols), dtype=np.uint16)
    meta = FileMetaDataset()
    meta.TransferSyntaxUID = ExplicitVRLittleEndian
    meta.MediaStorageSOPClassUID = XRayAngiographicImageStorage
    meta.MediaStorageSOPInstanceUID = generate_uid()
    ds = Dataset()
    ds.file_meta = meta
    ds.SOPClassUID = XRayAngiographicImageStorage
    ds.SOPInstanceUID = meta.MediaStorageSOPInstanceUID
    ds.Modality = "XA"
    ds.Rows, ds.Columns, ds.NumberOfFrames = rows, cols, n
    ds.SamplesPerPixel = 1
    ds.PhotometricInterpretation = "MONOCHROME2"
    ds.BitsAllocated, ds.BitsStored, ds.HighBit, ds.PixelRepresentation = 16, 12, 11, 0
    ds.ImagerPixelSpacing = [0.4, 0.4]
    ds.EstimatedRadiographicMagnificationFactor = 1.25
    ds.FrameTime = 33.3
    ds.PixelData = px.tobytes()
    ds.save_as(path, enforce_file_format=True)
    return path


def real_file(name: str) -> Path | None:
    env = os.environ.get("COAST_REAL_IMAGES")
    root = Path(env) if env else Path(__file__).resolve().parents[2] / "shared" / "real_images"
    p = root / "xa_phantom_vukicevic2018" / name
    return p if p.is_file() else None


@pytest.fixture
def runner() -> CliRunner:
    return CliRunner()


def test_info_json_keys_and_values(tmp_path, runner):
    path = xa_dicom(tmp_path / "run.dcm")
    result = runner.invoke(cli, ["info", str(path), "--json"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert list(data) == KEYS
    assert data["frames"] == 4 and data["width"] == 44 and data["height"] == 30
    assert data["dtype"] == "uint16"
    assert data["mm_per_px"] == pytest.approx(0.32)
    assert data["mm_per_px_source"] == ISO
    assert data["frame_time_s"] == pytest.approx(0.0333)
    assert data["modality"] == "XA"


def test_info_human_table(tmp_path, runner):
    path = xa_dicom(tmp_path / "run.dcm")
    result = runner.invoke(cli, ["info", str(path)])
    assert result.exit_code == 0, result.output
    out = result.stdout
    assert "frames" in out and " 4\n" in out
    assert "44 x 30 px" in out
    assert "0.3200 mm/px (from ImagerPixelSpacing/EstimatedRadiographicMagnificationFactor)" in out
    assert "0.0333 s" in out and "XA" in out and "uint16" in out


def test_info_user_spacing_and_bad_option(tmp_path, runner):
    path = xa_dicom(tmp_path / "run.dcm")
    result = runner.invoke(cli, ["info", str(path), "--json", "--mm-per-px", "0.5"])
    assert result.exit_code == 0
    data = json.loads(result.stdout)
    assert (data["mm_per_px"], data["mm_per_px_source"]) == (0.5, "user")
    bad = runner.invoke(cli, ["info", str(path), "--mm-per-px", "-2"])
    assert bad.exit_code == 2
    assert "Traceback" not in bad.output


def test_info_errors_exit_1_without_traceback(tmp_path, runner):
    (tmp_path / "noise.dcm").write_bytes(np.random.default_rng(0).bytes(2000))
    for target, needle in [
        (tmp_path / "noise.dcm", "not a DICOM file"),
        (tmp_path / "missing.png", "no such file"),
    ]:
        result = runner.invoke(cli, ["info", str(target)])
        assert result.exit_code == 1
        assert result.stderr.startswith("error: ") and needle in result.stderr
        assert str(target.name) in result.stderr
        assert "Traceback" not in result.stderr + result.stdout
        assert result.exception is None or isinstance(result.exception, SystemExit)
    (tmp_path / "empty").mkdir()
    result = runner.invoke(cli, ["info", str(tmp_path / "empty")])
    assert result.exit_code == 1 and "empty" in result.stderr


def test_info_folder_reports_skipped_files_on_stderr(tmp_path, runner):
    for i in range(3):
        cv2.imwrite(str(tmp_path / f"f{i}.png"), np.full((12, 16), 50 * i, np.uint8))
    (tmp_path / "notes.txt").write_text("x")
    result = runner.invoke(cli, ["info", str(tmp_path), "--json"])
    assert result.exit_code == 0
    assert json.loads(result.stdout)["frames"] == 3
    assert "warning:" in result.stderr and "notes.txt" in result.stderr
    assert "notes.txt" not in result.stdout  # stdout stays valid JSON


def test_info_folder_says_when_its_files_spacings_differ(tmp_path, runner):
    xa_dicom(tmp_path / "run.dcm", n=2)
    cv2.imwrite(str(tmp_path / "still.png"), np.full((30, 44), 80, np.uint8))
    result = runner.invoke(cli, ["info", str(tmp_path)])
    assert result.exit_code == 0, result.output
    line = next(x for x in result.stdout.splitlines() if x.startswith("mm/px varies"))
    assert "1 file, first run.dcm; none: 1 file, first still.png" in line


@pytest.mark.skipif(shutil.which("coast") is None, reason="the coast executable is not on PATH")
def test_installed_coast_executable(tmp_path):
    path = xa_dicom(tmp_path / "exe.dcm", n=2)
    proc = subprocess.run(
        ["coast", "info", str(path), "--json"],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=tmp_path,
    )
    assert proc.returncode == 0, proc.stderr
    data = json.loads(proc.stdout)
    assert list(data) == KEYS and data["frames"] == 2
    real = real_file("IM6.dcm")
    if real is not None:
        proc = subprocess.run(
            ["coast", "info", str(real), "--json"], capture_output=True, text=True, timeout=120
        )
        assert proc.returncode == 0, proc.stderr
        data = json.loads(proc.stdout)
        assert data["frames"] == 9 and data["mm_per_px"] == pytest.approx(0.2995, abs=5e-5)
    bad = subprocess.run(
        ["coast", "info", str(tmp_path / "nope.dcm")], capture_output=True, text=True, timeout=120
    )
    assert bad.returncode == 1
    assert bad.stderr.startswith("error: ") and "Traceback" not in bad.stderr


@pytest.mark.skipif(real_file("IM8.dcm") is None, reason="shared real XA files not present")
def test_info_real_im8(runner):
    result = runner.invoke(cli, ["info", str(real_file("IM8.dcm")), "--json"])
    assert result.exit_code == 0
    data = json.loads(result.stdout)
    assert (data["frames"], data["width"], data["height"], data["dtype"]) == (8, 512, 512, "uint8")
    assert data["mm_per_px"] == pytest.approx(0.2882, abs=5e-5)
    assert data["mm_per_px_source"] == ISO
    assert data["frame_time_s"] == pytest.approx(0.0667, abs=1e-4)


def test_installed_package_finds_its_data(tmp_path):
    """From a temporary cwd (so the source tree is not on the path by accident)."""
    code = (
        "import importlib.resources as r, tomllib, json\n"
        "p = r.files('coast_vision').joinpath('data', 'mechanism.toml')\n"
        "data = tomllib.loads(p.read_text(encoding='utf-8'))\n"
        "pipes = r.files('coast_vision.pipelines')\n"
        "print(json.dumps({'is_file': p.is_file(), 'keys': sorted(data),"
        " 'pipelines_dir': pipes.is_dir()}))\n"
    )
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    proc = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        env=env,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out["is_file"] is True
    assert "model" in out["keys"] and "limits" in out["keys"]
    assert out["pipelines_dir"] is True
