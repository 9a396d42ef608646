"""Tests of coast_vision.frames: every source kind, pixel spacing, timing, windowing, bad input.

All data are synthetic and made here (pydicom-written DICOM, gdcm-compressed DICOM, cv2 TIFF
stacks and MJPG videos), except the tests marked ``real`` that read the shared XA phantom files
when they are present.
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path

import cv2
import numpy as np
import pydicom
import pytest
from pydicom.dataset import Dataset, FileMetaDataset
from pydicom.sequence import Sequence
from pydicom.uid import (
    ExplicitVRLittleEndian,
    HTJ2KLossless,
    MultiFrameGrayscaleByteSecondaryCaptureImageStorage,
    MultiFrameGrayscaleWordSecondaryCaptureImageStorage,
    RLELossless,
    SecondaryCaptureImageStorage,
    XRayAngiographicImageStorage,
    XRayRadiofluoroscopicImageStorage,
    generate_uid,
)

from coast_vision.errors import CoastError, DecoderMissingError, FrameReadError, SettingsError
from coast_vision.frames import (
    Frame,
    FrameReadWarning,
    PixelSpacingWarning,
    SourceInfo,
    natural_key,
    probe,
    read_frames,
    to_uint8,
)

ISO = "ImagerPixelSpacing/EstimatedRadiographicMagnificationFactor"


# ---------------------------------------------------------------------------------------------
# Builders
# ---------------------------------------------------------------------------------------------


def stack(n: int, h: int = 40, w: int = 56, *, bits: int = 8, seed: int = 0) -> np.ndarray:
    """n distinct frames: a gradient plus noise plus a per-frame offset (so frames differ)."""
    rng = np.random.default_rng(seed)
    top = 2**bits - 1
    yy, xx = np.mgrid[0:h, 0:w]
    base = (xx / (w - 1) * 0.6 + yy / (h - 1) * 0.2) * top
    out = np.empty((n, h, w), np.uint8 if bits <= 8 else np.uint16)
    for i in range(n):
        frame = base + rng.normal(0, 0.03 * top, (h, w)) + i * 0.02 * top
        out[i] = np.clip(np.rint(frame), 0, top)
    return out


def make_dicom(
    path: Path,
    pixels: np.ndarray,
    *,
    sop=XRayAngiographicImageStorage,
    modality: str = "XA",
    bits_stored: int | None = None,
    photometric: str = "MONOCHROME2",
    signed: bool = False,
    **tags,
) -> Path:
    """Write an uncompressed (Explicit VR Little Endian) DICOM; ``tags`` are set verbatim."""
    pixels = np.asarray(pixels)
    colour = pixels.ndim == 4 or (pixels.ndim == 3 and photometric == "RGB")
    if pixels.ndim == 2 or (colour and pixels.ndim == 3):
        pixels = pixels[None]
    n, rows, cols = pixels.shape[:3]
    bits = pixels.dtype.itemsize * 8
    meta = FileMetaDataset()
    meta.TransferSyntaxUID = ExplicitVRLittleEndian
    meta.MediaStorageSOPClassUID = sop
    meta.MediaStorageSOPInstanceUID = generate_uid()
    ds = Dataset()
    ds.file_meta = meta
    ds.SOPClassUID = sop
    ds.SOPInstanceUID = meta.MediaStorageSOPInstanceUID
    ds.StudyInstanceUID = generate_uid()
    ds.SeriesInstanceUID = generate_uid()
    ds.Modality = modality
    ds.Rows, ds.Columns = rows, cols
    if n > 1 or sop not in (SecondaryCaptureImageStorage,):
        ds.NumberOfFrames = n
    ds.SamplesPerPixel = 3 if colour else 1
    if colour:
        ds.PlanarConfiguration = 0
    ds.PhotometricInterpretation = photometric
    ds.BitsAllocated = bits
    ds.BitsStored = bits_stored or bits
    ds.HighBit = ds.BitsStored - 1
    ds.PixelRepresentation = 1 if signed else 0
    for key, value in tags.items():
        setattr(ds, key, value)
    ds.PixelData = np.ascontiguousarray(pixels).tobytes()
    ds.save_as(path, enforce_file_format=True)
    return path


def gdcm_compress(src: Path, dst: Path, syntax: str) -> Path:
    """Re-encode ``src`` with gdcm (``syntax`` a gdcm.TransferSyntax name); skip if impossible."""
    gdcm = pytest.importorskip("gdcm")
    reader = gdcm.ImageReader()
    reader.SetFileName(str(src))
    if not reader.Read():
        pytest.skip("gdcm cannot read the source file")
    change = gdcm.ImageChangeTransferSyntax()
    change.SetTransferSyntax(gdcm.TransferSyntax(getattr(gdcm.TransferSyntax, syntax)))
    change.SetInput(reader.GetImage())
    if not change.Change():
        pytest.skip(f"gdcm cannot encode {syntax} here")
    writer = gdcm.ImageWriter()
    writer.SetFileName(str(dst))
    writer.SetFile(reader.GetFile())
    writer.SetImage(change.GetOutput())
    if not writer.Write():
        pytest.skip(f"gdcm cannot write {syntax} here")
    return dst


def real_dir() -> Path | None:
    env = os.environ.get("COAST_REAL_IMAGES")
    root = Path(env) if env else Path(__file__).resolve().parents[2] / "shared" / "real_images"
    folder = root / "xa_phantom_vukicevic2018"
    if (folder / "IM6.dcm").is_file() and (folder / "IM8.dcm").is_file():
        return folder
    return None


REAL = real_dir()
needs_real = pytest.mark.skipif(REAL is None, reason="shared real XA files not present")


def images(frames) -> np.ndarray:
    return np.stack([f.image for f in frames])


# ---------------------------------------------------------------------------------------------
# DICOM: uncompressed, SOP classes, depths
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "sop, modality",
    [
        (XRayAngiographicImageStorage, "XA"),
        (XRayRadiofluoroscopicImageStorage, "RF"),
        (MultiFrameGrayscaleByteSecondaryCaptureImageStorage, "OT"),
    ],
)
def test_dicom_multiframe_8bit_sop_classes(tmp_path, sop, modality):
    px = stack(5)
    path = make_dicom(tmp_path / "a.dcm", px, sop=sop, modality=modality, PixelSpacing=[0.25, 0.25])
    frames = list(read_frames(path))
    assert [f.index for f in frames] == [0, 1, 2, 3, 4]
    np.testing.assert_array_equal(images(frames), px)
    assert frames[0].image.dtype == np.uint8 and frames[0].image.ndim == 2
    assert all(f.modality == modality for f in frames)
    assert frames[0].mm_per_px == pytest.approx(0.25)
    assert frames[0].mm_per_px_source == "PixelSpacing"
    assert frames[0].source == str(path)


@pytest.mark.parametrize("bits_stored", [16, 12])
def test_dicom_16bit_keeps_depth(tmp_path, bits_stored):
    px = stack(3, bits=bits_stored)
    path = make_dicom(
        tmp_path / "w.dcm",
        px,
        sop=MultiFrameGrayscaleWordSecondaryCaptureImageStorage,
        modality="OT",
        bits_stored=bits_stored,
    )
    frames = list(read_frames(path))
    assert frames[0].image.dtype == np.uint16
    np.testing.assert_array_equal(images(frames), px)
    info = probe(path)
    assert (info.frames, info.width, info.height, info.dtype) == (3, 56, 40, "uint16")


def test_dicom_single_frame_secondary_capture_without_number_of_frames(tmp_path):
    px = stack(1)[0]
    path = make_dicom(tmp_path / "sc.dcm", px, sop=SecondaryCaptureImageStorage, modality="OT")
    assert "NumberOfFrames" not in pydicom.dcmread(path)
    (frame,) = read_frames(path)
    np.testing.assert_array_equal(frame.image, px)
    assert probe(path).frames == 1


def test_dicom_signed_16bit(tmp_path):
    px = (stack(2, bits=12).astype(np.int32) - 2048).astype(np.int16)
    path = make_dicom(tmp_path / "s.dcm", px, signed=True, bits_stored=12)
    frames = list(read_frames(path))
    assert frames[0].image.dtype == np.int16
    np.testing.assert_array_equal(images(frames), px)
    assert probe(path).dtype == "int16"


def test_dicom_rgb_is_converted_to_gray(tmp_path):
    rng = np.random.default_rng(3)
    rgb = rng.integers(0, 256, (2, 20, 30, 3), dtype=np.uint8)
    path = make_dicom(
        tmp_path / "rgb.dcm",
        rgb,
        sop=SecondaryCaptureImageStorage,
        photometric="RGB",
        modality="OT",
    )
    frames = list(read_frames(path))
    assert frames[0].image.shape == (20, 30)
    for f, src in zip(frames, rgb, strict=True):
        np.testing.assert_array_equal(f.image, cv2.cvtColor(src, cv2.COLOR_RGB2GRAY))


def test_monochrome1_is_inverted_and_window_follows(tmp_path):
    px = stack(2, bits=12)
    path = make_dicom(
        tmp_path / "m1.dcm",
        px,
        bits_stored=12,
        photometric="MONOCHROME1",
        WindowCenter=1000,
        WindowWidth=400,
    )
    frames = list(read_frames(path))
    np.testing.assert_array_equal(images(frames), 4095 - px)
    assert frames[0].window == pytest.approx((4095 - 1000, 400))
    # the stored value 1000 (window centre, mid-grey) is still mid-grey after inversion
    probe_img = np.array([[4095 - 1000, 4095 - 800, 4095 - 1200]], np.uint16)
    out = to_uint8(probe_img, window=frames[0].window)
    assert out[0, 0] == pytest.approx(128, abs=1)
    assert out[0, 1] == 255 and out[0, 2] == 0  # stored 800 was bright in MONOCHROME1


def test_window_is_converted_to_stored_units_with_rescale(tmp_path):
    px = stack(1, bits=12)
    path = make_dicom(
        tmp_path / "ct.dcm",
        px,
        bits_stored=12,
        RescaleSlope=2.0,
        RescaleIntercept=-1024.0,
        WindowCenter=40.0,
        WindowWidth=400.0,
    )
    (frame,) = read_frames(path)
    np.testing.assert_array_equal(frame.image, px[0])  # raw stored values, no rescale
    assert frame.window == pytest.approx(((40.0 + 1024.0) / 2.0, 200.0))


# ---------------------------------------------------------------------------------------------
# DICOM: compressed
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("bits", [8, 16])
def test_dicom_rle_lossless(tmp_path, bits):
    px = stack(3, bits=bits)
    src = make_dicom(tmp_path / "u.dcm", px, PixelSpacing=[0.3, 0.3])
    ds = pydicom.dcmread(src)
    ds.compress(RLELossless)
    ds.save_as(tmp_path / "rle.dcm")
    assert pydicom.dcmread(tmp_path / "rle.dcm").file_meta.TransferSyntaxUID == RLELossless
    frames = list(read_frames(tmp_path / "rle.dcm"))
    np.testing.assert_array_equal(images(frames), px)
    assert frames[0].mm_per_px == pytest.approx(0.3)


@pytest.mark.parametrize(
    "syntax, bits, tol",
    [
        ("JPEGLosslessProcess14_1", 8, 0),
        ("JPEGLosslessProcess14_1", 16, 0),
        ("JPEGBaselineProcess1", 8, 3),
        ("JPEG2000Lossless", 8, 0),
        ("JPEG2000Lossless", 16, 0),
        ("JPEGLSLossless", 8, 0),
    ],
)
def test_dicom_compressed_with_gdcm(tmp_path, syntax, bits, tol):
    px = stack(3, bits=12 if bits == 16 else 8)
    src = make_dicom(
        tmp_path / "u.dcm",
        px,
        bits_stored=12 if bits == 16 else 8,
        ImagerPixelSpacing=[0.4, 0.4],
        EstimatedRadiographicMagnificationFactor=1.25,
        FrameTime=40.0,
    )
    dst = gdcm_compress(src, tmp_path / f"{syntax}.dcm", syntax)
    ds = pydicom.dcmread(dst, stop_before_pixels=True)
    assert ds.file_meta.TransferSyntaxUID.is_compressed
    frames = list(read_frames(dst))
    got = images(frames).astype(int)
    assert got.shape == px.shape
    assert np.abs(got - px.astype(int)).max() <= tol
    assert frames[1].mm_per_px == pytest.approx(0.4 / 1.25)
    assert frames[1].mm_per_px_source == ISO
    assert frames[2].time_s == pytest.approx(0.08)


def test_decoder_missing_names_package_and_syntax(tmp_path):
    """HTJ2K has no decoder here (neither gdcm nor pylibjpeg-openjpeg handles it)."""
    from pydicom.encaps import encapsulate
    from pydicom.pixels import get_decoder

    if get_decoder(HTJ2KLossless).is_available:
        pytest.skip("an HTJ2K decoder is installed here")
    path = make_dicom(tmp_path / "u.dcm", stack(2))
    ds = pydicom.dcmread(path)
    ds.file_meta.TransferSyntaxUID = HTJ2KLossless
    ds.PixelData = encapsulate([b"\xff\x4f\xff\x51" + bytes(60)] * 2)
    ds["PixelData"].VR = "OB"
    ds.save_as(tmp_path / "htj2k.dcm")
    with pytest.raises(DecoderMissingError) as err:
        read_frames(tmp_path / "htj2k.dcm")
    msg = str(err.value)
    assert "htj2k.dcm" in msg and "High-Throughput JPEG 2000" in msg
    assert "pip install pylibjpeg pylibjpeg-openjpeg" in msg
    with pytest.raises(DecoderMissingError):
        probe(tmp_path / "htj2k.dcm")


def test_decoder_missing_when_no_plugin_is_available(tmp_path, monkeypatch):
    from pydicom.pixels import get_decoder

    src = make_dicom(tmp_path / "u.dcm", stack(2))
    dst = gdcm_compress(src, tmp_path / "jl.dcm", "JPEGLosslessProcess14_1")
    decoder = get_decoder(pydicom.dcmread(dst, stop_before_pixels=True).file_meta.TransferSyntaxUID)
    monkeypatch.setattr(decoder, "_available", {})
    with pytest.raises(
        DecoderMissingError, match=r"jl\.dcm.*JPEG Lossless.*pip install python-gdcm"
    ):
        list(read_frames(dst))


# ---------------------------------------------------------------------------------------------
# Pixel spacing
# ---------------------------------------------------------------------------------------------


def test_spacing_precedence(tmp_path):
    px = stack(1)
    both = make_dicom(
        tmp_path / "both.dcm",
        px,
        PixelSpacing=[0.2, 0.2],
        ImagerPixelSpacing=[0.4, 0.4],
        EstimatedRadiographicMagnificationFactor=1.6,
    )
    iso = make_dicom(
        tmp_path / "iso.dcm",
        px,
        ImagerPixelSpacing=[0.4, 0.4],
        EstimatedRadiographicMagnificationFactor=1.6,
    )
    none = make_dicom(tmp_path / "none.dcm", px)
    assert probe(both).mm_per_px == pytest.approx(0.2)
    assert probe(both).mm_per_px_source == "PixelSpacing"
    assert probe(iso).mm_per_px == pytest.approx(0.25)
    assert probe(iso).mm_per_px_source == ISO
    info = probe(none)
    assert info.mm_per_px is None and info.mm_per_px_source == "none"
    zero = make_dicom(tmp_path / "zero.dcm", px, ImagerPixelSpacing=[0.4, 0.4],
                      EstimatedRadiographicMagnificationFactor=0.0)
    with pytest.warns(UserWarning, match=r"an EstimatedRadiographicMagnificationFactor of 0, "
                                         r"which cannot be right: this is the spacing at the "
                                         r"detector"):
        (f,) = read_frames(zero)
    assert (f.mm_per_px, f.mm_per_px_source) == (0.4, "ImagerPixelSpacing")
    for p in (both, iso, none):  # a user value always wins
        (f,) = read_frames(p, mm_per_px=0.123)
        assert (f.mm_per_px, f.mm_per_px_source) == (0.123, "user")
        assert probe(p, mm_per_px=0.123).mm_per_px_source == "user"


def test_imager_spacing_without_magnification_warns(tmp_path):
    path = make_dicom(tmp_path / "det.dcm", stack(1), ImagerPixelSpacing=[0.39, 0.39])
    with pytest.warns(PixelSpacingWarning, match="detector"):
        (f,) = read_frames(path)
    assert f.mm_per_px == pytest.approx(0.39)
    assert f.mm_per_px_source == "ImagerPixelSpacing"


def test_non_square_pixels_warn_and_use_mean(tmp_path):
    path = make_dicom(tmp_path / "ns.dcm", stack(1), PixelSpacing=[0.2, 0.3])
    with pytest.warns(PixelSpacingWarning, match="non-square"):
        info = probe(path)
    assert info.mm_per_px == pytest.approx(0.25)


def test_enhanced_shared_functional_group_spacing(tmp_path):
    measures = Dataset()
    measures.PixelSpacing = [0.15, 0.15]
    group = Dataset()
    group.PixelMeasuresSequence = Sequence([measures])
    path = make_dicom(
        tmp_path / "enh.dcm", stack(2), SharedFunctionalGroupsSequence=Sequence([group])
    )
    info = probe(path)
    assert info.mm_per_px == pytest.approx(0.15) and info.mm_per_px_source == "PixelSpacing"


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), "abc"])
def test_bad_user_spacing_is_a_settings_error(tmp_path, bad):
    path = make_dicom(tmp_path / "a.dcm", stack(1))
    with pytest.raises(SettingsError, match="mm_per_px"):
        read_frames(path, mm_per_px=bad)


# ---------------------------------------------------------------------------------------------
# Frame times
# ---------------------------------------------------------------------------------------------


def test_frame_time(tmp_path):
    path = make_dicom(
        tmp_path / "ft.dcm", stack(4), FrameTime=66.6667, FrameIncrementPointer=0x00181063
    )
    frames = list(read_frames(path))
    np.testing.assert_allclose([f.time_s for f in frames], np.arange(4) * 0.0666667)
    assert frames[0].time_source == "FrameTime"
    assert probe(path).frame_time_s == pytest.approx(0.0666667)


def test_frame_time_vector(tmp_path):
    path = make_dicom(
        tmp_path / "ftv.dcm",
        stack(4),
        FrameTimeVector=[0.0, 30.0, 50.0, 40.0],
        FrameIncrementPointer=0x00181065,
    )
    frames = list(read_frames(path, frames=[3, 1]))
    assert [f.time_s for f in frames] == pytest.approx([0.12, 0.03])
    assert frames[0].time_source == "FrameTimeVector"
    assert probe(path).frame_time_s == pytest.approx(0.04)


def test_cine_rate_then_index(tmp_path):
    cine = make_dicom(tmp_path / "cine.dcm", stack(3), CineRate=25)
    assert [f.time_s for f in read_frames(cine)] == pytest.approx([0.0, 0.04, 0.08])
    assert next(read_frames(cine)).time_source == "CineRate"
    shown = make_dicom(tmp_path / "shown.dcm", stack(3), RecommendedDisplayFrameRate=10)
    frames = list(read_frames(shown))
    assert [f.time_s for f in frames] == pytest.approx([0.0, 0.1, 0.2])
    assert frames[0].time_source == "RecommendedDisplayFrameRate"  # (it was said CineRate)
    plain = make_dicom(tmp_path / "plain.dcm", stack(3))
    frames = list(read_frames(plain))
    assert [f.time_s for f in frames] == [0.0, 1.0, 2.0]
    assert frames[0].time_source == "index"
    assert probe(plain).frame_time_s is None


# ---------------------------------------------------------------------------------------------
# Frame selection
# ---------------------------------------------------------------------------------------------


def test_frame_selection_forms(tmp_path):
    px = stack(6)
    path = make_dicom(tmp_path / "sel.dcm", px)
    assert [f.index for f in read_frames(path, frames=2)] == [2]
    assert [f.index for f in read_frames(path, frames=-1)] == [5]
    assert [f.index for f in read_frames(path, frames=slice(1, None, 2))] == [1, 3, 5]
    assert [f.index for f in read_frames(path, frames=np.array([4, 0, 4]))] == [4, 0, 4]
    assert [f.index for f in read_frames(path, frames=range(2))] == [0, 1]
    (f4,) = read_frames(path, frames=4)
    np.testing.assert_array_equal(f4.image, px[4])


def test_frame_out_of_range_is_a_clear_error(tmp_path):
    path = make_dicom(tmp_path / "six.dcm", stack(6))
    with pytest.raises(FrameReadError, match=r"frame 6 requested but .*six\.dcm has 6 frame"):
        read_frames(path, frames=6)
    with pytest.raises(FrameReadError, match="frame -7"):
        read_frames(path, frames=[0, -7])
    with pytest.raises(TypeError):
        read_frames(path, frames=True)
    with pytest.raises(TypeError):
        read_frames(path, frames="0:3")


# ---------------------------------------------------------------------------------------------
# Images and TIFF stacks
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("ext", [".png", ".bmp", ".pgm", ".tif"])
def test_single_gray_images_lossless(tmp_path, ext):
    px = stack(1)[0]
    path = tmp_path / f"img{ext}"
    assert cv2.imwrite(str(path), px)
    (f,) = read_frames(path)
    np.testing.assert_array_equal(f.image, px)
    assert (f.index, f.time_s, f.mm_per_px, f.mm_per_px_source) == (0, 0.0, None, "none")


def test_jpeg_and_colour_png_become_gray(tmp_path):
    rng = np.random.default_rng(5)
    bgr = rng.integers(0, 256, (30, 40, 3), dtype=np.uint8)
    cv2.imwrite(str(tmp_path / "c.png"), bgr)
    (f,) = read_frames(tmp_path / "c.png")
    np.testing.assert_array_equal(f.image, cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY))
    smooth = cv2.GaussianBlur(bgr, (0, 0), 3)
    cv2.imwrite(str(tmp_path / "c.jpg"), smooth, [cv2.IMWRITE_JPEG_QUALITY, 95])
    (j,) = read_frames(tmp_path / "c.jpg")
    assert j.image.shape == (30, 40) and j.image.dtype == np.uint8
    ref = cv2.cvtColor(smooth, cv2.COLOR_BGR2GRAY).astype(int)
    assert np.abs(j.image.astype(int) - ref).mean() < 3


@pytest.mark.parametrize("ext", [".png", ".jpg", ".bmp", ".pgm"])
def test_an_image_reads_the_same_by_path_and_from_its_bytes(tmp_path, ext):
    """An ASCII path is opened by OpenCV itself; any other one (which OpenCV does not open on
    every platform) is read as bytes and decoded in memory: the same pixels either way."""
    rng = np.random.default_rng(8)
    px = cv2.GaussianBlur(rng.integers(0, 256, (48, 64, 3), dtype=np.uint8), (0, 0), 2)
    if ext == ".pgm":
        px = px[:, :, 0].copy()
    plain, other = tmp_path / f"plain{ext}", tmp_path / f"réseau_血管{ext}"
    assert cv2.imwrite(str(plain), px)
    other.write_bytes(plain.read_bytes())
    (a,) = read_frames(plain)
    (b,) = read_frames(other)
    want = cv2.imdecode(np.frombuffer(plain.read_bytes(), np.uint8), cv2.IMREAD_UNCHANGED)
    if want.ndim == 3:
        want = cv2.cvtColor(want, cv2.COLOR_BGR2GRAY)
    np.testing.assert_array_equal(a.image, want)
    np.testing.assert_array_equal(a.image, b.image)
    assert b.source == str(other)


@pytest.mark.parametrize("ext", [".png", ".pgm", ".tif"])
def test_16bit_images_stay_16bit(tmp_path, ext):
    px = stack(1, bits=16)[0]
    path = tmp_path / f"deep{ext}"
    assert cv2.imwrite(str(path), px)
    (f,) = read_frames(path)
    assert f.image.dtype == np.uint16
    np.testing.assert_array_equal(f.image, px)
    assert probe(path).dtype == "uint16"


@pytest.mark.parametrize("bits", [8, 16])
def test_tiff_stack(tmp_path, bits):
    px = stack(4, bits=bits)
    path = tmp_path / "stack.tiff"
    assert cv2.imwritemulti(str(path), list(px))
    info = probe(path)
    assert (info.frames, info.width, info.height, info.dtype) == (4, 56, 40, str(px.dtype))
    assert info.kind == "tiff"
    frames = list(read_frames(path))
    np.testing.assert_array_equal(images(frames), px)
    (f2,) = read_frames(path, frames=2)
    np.testing.assert_array_equal(f2.image, px[2])


def test_tiff_stack_random_order_and_long_stack(tmp_path):
    px = stack(70, 12, 16, bits=16)  # more pages than one decoding chunk
    path = tmp_path / "long.tif"
    assert cv2.imwritemulti(str(path), list(px))
    order = [69, 3, 4, 0, 40, 41, 3]
    np.testing.assert_array_equal(images(read_frames(path, frames=order)), px[order])
    np.testing.assert_array_equal(images(read_frames(path)), px)


@pytest.mark.parametrize("keep", [0.5, 0.999])
def test_truncated_tiff_stack_gives_complete_pages_then_fails(tmp_path, keep):
    px = stack(5, bits=16)
    path = tmp_path / "cut.tif"
    assert cv2.imwritemulti(str(path), list(px))
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * keep)])
    got = []
    with pytest.raises(FrameReadError, match=r"cut\.tif: page \d: .*truncated"):
        for f in read_frames(path):
            got.append(f)
    assert 1 <= len(got) < 5
    np.testing.assert_array_equal(images(got), px[: len(got)])
    with pytest.raises(FrameReadError, match=r"cut\.tif: .*truncated.*readable"):
        probe(path)


def test_image_with_unknown_suffix_is_sniffed(tmp_path):
    px = stack(1)[0]
    ok, buf = cv2.imencode(".png", px)
    (tmp_path / "frame.raw").write_bytes(buf.tobytes())
    (f,) = read_frames(tmp_path / "frame.raw")
    np.testing.assert_array_equal(f.image, px)


# ---------------------------------------------------------------------------------------------
# Folders
# ---------------------------------------------------------------------------------------------


def test_folder_natural_order_and_skips_with_warning(tmp_path):
    px = stack(3)
    for name, img in zip(["f10.png", "f2.png", "F1.png"], [px[2], px[1], px[0]], strict=True):
        cv2.imwrite(str(tmp_path / name), img)
    (tmp_path / "notes.txt").write_text("not an image")
    (tmp_path / ".DS_Store").write_bytes(b"\0\0")
    with pytest.warns(FrameReadWarning, match=r"notes\.txt.*not an image") as rec:
        frames = list(read_frames(tmp_path))
    assert [Path(f.source).name for f in frames] == ["F1.png", "f2.png", "f10.png"]
    np.testing.assert_array_equal(images(frames), px)
    assert [f.index for f in frames] == [0, 1, 2]
    assert not any(".DS_Store" in str(w.message) for w in rec)
    assert sorted(["f10", "f2", "f1"], key=natural_key) == ["f1", "f2", "f10"]
    # case-blind before the numbers ("IMG2" came before "img1"); case and zeros break ties
    assert sorted(["img10", "IMG2", "img1"], key=natural_key) == ["img1", "IMG2", "img10"]
    assert sorted(["a02", "a2", "A2"], key=natural_key) == ["A2", "a02", "a2"]


def test_folder_bad_file_is_reported_and_others_come(tmp_path):
    px = stack(4)
    for i in range(4):
        cv2.imwrite(str(tmp_path / f"im{i}.png"), px[i])
    data = (tmp_path / "im2.png").read_bytes()
    (tmp_path / "im2.png").write_bytes(data[: len(data) // 2])
    with pytest.warns(FrameReadWarning) as rec:
        frames = list(read_frames(tmp_path))
    assert [f.index for f in frames] == [0, 1, 3]
    np.testing.assert_array_equal(images(frames), px[[0, 1, 3]])
    bad = [w.message for w in rec if isinstance(w.message, FrameReadWarning)]
    assert len(bad) == 1
    assert bad[0].path.endswith("im2.png") and "truncated" in bad[0].reason
    with pytest.raises(FrameReadError, match=r"im2\.png.*truncated"):
        list(read_frames(tmp_path, on_error="raise"))


def test_on_error_yield_gives_each_unreadable_frame_in_its_place(tmp_path):
    """``on_error="yield"``: a frame that cannot be read comes as its FrameReadError, with its
    index, and the frames after it still come: a folder's truncated file (no warning then), a
    DICOM frame whose compressed data are damaged, and each frame a truncated DICOM does not
    hold (reading stopped at the first of these)."""
    from pydicom.encaps import encapsulate, generate_frames

    px = stack(4)
    folder = tmp_path / "pngs"
    folder.mkdir()
    for i in range(4):
        cv2.imwrite(str(folder / f"im{i}.png"), px[i])
    data = (folder / "im2.png").read_bytes()
    (folder / "im2.png").write_bytes(data[: len(data) // 2])
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no FrameReadWarning: the error is the item
        items = list(read_frames(folder, on_error="yield"))
    assert [(type(it).__name__, it.index) for it in items] == [
        ("Frame", 0), ("Frame", 1), ("FrameReadError", 2), ("Frame", 3)]
    assert "im2.png" in str(items[2]) and "truncated" in str(items[2])
    np.testing.assert_array_equal(items[3].image, px[3])

    src = make_dicom(tmp_path / "u.dcm", px)
    ds = pydicom.dcmread(src)
    ds.compress(RLELossless)
    frags = [bytearray(f) for f in generate_frames(ds.PixelData, number_of_frames=4)]
    frags[1][0:4] = (99).to_bytes(4, "little")  # an RLE header of 99 segments: undecodable
    ds.PixelData = encapsulate([bytes(f) for f in frags])
    ds.save_as(tmp_path / "rle.dcm")
    items = list(read_frames(tmp_path / "rle.dcm", frames=[3, 1, 0], on_error="yield"))
    assert [(type(it).__name__, it.index) for it in items] == [
        ("Frame", 3), ("FrameReadError", 1), ("Frame", 0)]
    assert "frame 1" in str(items[1])
    np.testing.assert_array_equal(items[2].image, px[0])
    with pytest.raises(FrameReadError, match="frame 1"):  # the default: it raises
        list(read_frames(tmp_path / "rle.dcm"))

    cut = make_dicom(tmp_path / "cut.dcm", px)
    data = cut.read_bytes()
    cut.write_bytes(data[: len(data) - px[0].size - 10])  # frame 2 cut, frame 3 gone
    items = list(read_frames(cut, on_error="yield"))
    assert [(type(it).__name__, it.index) for it in items] == [
        ("Frame", 0), ("Frame", 1), ("FrameReadError", 2), ("FrameReadError", 3)]
    assert all("truncated" in str(it) and "(2 complete)" in str(it) for it in items[2:])
    with pytest.raises(ValueError, match="'warn', 'raise' or 'yield'"):
        read_frames(cut, on_error="skip")


def test_a_multiframe_file_s_unreadable_frame_in_a_folder_names_both_indices(tmp_path):
    """Folder frame 2 is frame 1 of the DICOM in it: its error names the file's frame and the
    folder's (``coast tip DIR --frame 2`` said only "a1.dcm: frame 1: ...")."""
    cv2.imwrite(str(tmp_path / "a0.png"), stack(1)[0])
    dcm = make_dicom(tmp_path / "a1.dcm", stack(3))
    dcm.write_bytes(dcm.read_bytes()[:-3000])  # frame 1 cut, frame 2 gone
    items = list(read_frames(tmp_path, on_error="yield"))
    assert [(type(it).__name__, it.index) for it in items] == [
        ("Frame", 0), ("Frame", 1), ("FrameReadError", 2), ("FrameReadError", 3)]
    assert "a1.dcm: frame 1: the pixel data are truncated" in str(items[2])
    assert str(items[2]).endswith(f"(frame 2 of {tmp_path})")
    with pytest.raises(FrameReadError, match=r"a1\.dcm: frame 2: .*\(frame 3 of "):
        list(read_frames(tmp_path, frames=[3], on_error="raise"))


def test_on_error_yield_ends_a_video_with_its_error(tmp_path):
    """A video cannot skip a frame it cannot read: its error, with the index asked for, is the
    last item."""
    path = tmp_path / "clip.avi"
    write_video(path)
    items = list(read_frames(path, frames=[1, 20, 3], on_error="yield"))
    assert [(type(it).__name__, it.index) for it in items] == [
        ("Frame", 1), ("FrameReadError", 20)]
    assert "frame 20 requested but the video ended" in str(items[1])


def test_folder_of_dicoms_and_multiframe_counts(tmp_path):
    a = make_dicom(tmp_path / "s1.dcm", stack(2, seed=1), PixelSpacing=[0.5, 0.5])
    b = make_dicom(tmp_path / "s2.dcm", stack(3, seed=2), PixelSpacing=[0.5, 0.5])
    (tmp_path / "bad.dcm").write_bytes(np.random.default_rng(0).bytes(500))
    with pytest.warns(FrameReadWarning, match=r"bad\.dcm.*not a DICOM"):
        frames = list(read_frames(tmp_path, frames=[1, 2, 4]))
    assert [(Path(f.source).name, f.index) for f in frames] == [
        ("s1.dcm", 1),
        ("s2.dcm", 2),
        ("s2.dcm", 4),
    ]
    np.testing.assert_array_equal(frames[2].image, stack(3, seed=2)[2])
    assert frames[0].mm_per_px == 0.5 and frames[0].modality == "XA"
    with pytest.warns(FrameReadWarning):
        info = probe(tmp_path)
    assert info.frames == 5 and info.kind == "folder"
    assert a.exists() and b.exists()


def test_folder_spacing_warning_is_given_once(tmp_path):
    for i in range(3):
        make_dicom(tmp_path / f"d{i}.dcm", stack(1, seed=i), ImagerPixelSpacing=[0.39, 0.39])
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        frames = list(read_frames(tmp_path))
    assert len(frames) == 3 and all(f.mm_per_px_source == "ImagerPixelSpacing" for f in frames)
    spacing = [w for w in rec if issubclass(w.category, PixelSpacingWarning)]
    assert len(spacing) == 1 and "detector" in str(spacing[0].message)


def test_folder_info_says_when_its_files_carry_different_spacings(tmp_path):
    """The folder's info reports the first frame's spacing; when its files' differ (exported
    PNGs beside a DICOM, two series), it says so, file counts and the first of each, instead
    of letting the first stand for all."""
    make_dicom(tmp_path / "a1.dcm", stack(2, seed=1), PixelSpacing=[0.5, 0.5])
    make_dicom(tmp_path / "a2.dcm", stack(1, seed=2), PixelSpacing=[0.5004, 0.5004])  # same
    make_dicom(tmp_path / "b.dcm", stack(1, seed=3), PixelSpacing=[0.25, 0.25])
    for i in range(2):
        cv2.imwrite(str(tmp_path / f"c{i}.png"), stack(1, seed=4 + i)[0])
    info = probe(tmp_path)
    assert info.mm_per_px == 0.5 and info.frames == 6
    varies = dict(info.details)["mm/px varies"]
    assert varies == ("0.5000 mm/px (from PixelSpacing): 2 files, first a1.dcm; "
                      "0.2500 mm/px (from PixelSpacing): 1 file, first b.dcm; "
                      "none: 2 files, first c0.png")
    # a user's spacing is every frame's: nothing varies
    assert "mm/px varies" not in dict(probe(tmp_path, mm_per_px=0.3).details)
    for f in ("b.dcm", "c0.png", "c1.png"):
        (tmp_path / f).unlink()
    assert "mm/px varies" not in dict(probe(tmp_path).details)


def test_empty_folder_and_folder_without_images(tmp_path):
    (tmp_path / "empty").mkdir()
    with pytest.raises(FrameReadError, match="empty"):
        read_frames(tmp_path / "empty")
    (tmp_path / "docs").mkdir()
    (tmp_path / "docs" / "readme.md").write_text("x")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(FrameReadError, match=r"docs.*no image files.*readme\.md"):
            read_frames(tmp_path / "docs")


# ---------------------------------------------------------------------------------------------
# Bad files
# ---------------------------------------------------------------------------------------------


def test_truncated_png(tmp_path):
    cv2.imwrite(str(tmp_path / "t.png"), stack(1)[0])
    data = (tmp_path / "t.png").read_bytes()
    (tmp_path / "t.png").write_bytes(data[: len(data) - 40])
    with pytest.raises(FrameReadError, match=r"t\.png.*truncated PNG"):
        list(read_frames(tmp_path / "t.png"))
    with pytest.raises(FrameReadError, match=r"t\.png.*truncated"):
        probe(tmp_path / "t.png")


@pytest.mark.parametrize("name", ["t.jpg", "réseau_t.jpeg"])
def test_a_truncated_jpeg_is_refused(tmp_path, name):
    """A JPEG cut to its first third: OpenCV decodes it without an error, the rows it did not
    get a flat gray, and it was read as a frame. It is refused, by path and from its bytes (a
    non-ASCII name); data after the end-of-image marker are allowed."""
    rng = np.random.default_rng(3)
    px = cv2.GaussianBlur(rng.integers(0, 256, (256, 256), dtype=np.uint8), (0, 0), 2)
    path = tmp_path / name
    ok, buf = cv2.imencode(".jpg", px)
    assert ok
    data = buf.tobytes()
    for trailer in (bytes(100), bytes(5000), b"\x00\x00\x00\x18ftypmp42" + bytes(9000)):
        # padding, or a motion photo's video, after the marker: still a whole image
        path.write_bytes(data + trailer)
        (f,) = read_frames(path)
        assert f.image.shape == px.shape
    path.write_bytes(data[: len(data) // 3])
    with pytest.raises(FrameReadError, match=r"t\.jpe?g: cannot read: truncated JPEG"):
        list(read_frames(path))
    with pytest.raises(FrameReadError, match="truncated JPEG"):
        probe(path)


def test_a_corrupt_png_is_decoded_once(tmp_path, capfd):
    """A PNG whose pixel data are damaged: one message from libpng on stderr (it printed two:
    the file was decoded by name and then its bytes again, to the same end), and the error."""
    cv2.imwrite(str(tmp_path / "c.png"), stack(1)[0])
    data = bytearray((tmp_path / "c.png").read_bytes())
    i = data.index(b"IDAT") + 40
    data[i:i + 200] = bytes(200)  # zeros inside the compressed rows
    (tmp_path / "c.png").write_bytes(bytes(data))
    capfd.readouterr()
    with pytest.raises(FrameReadError, match=r"c\.png: cannot read"):
        list(read_frames(tmp_path / "c.png"))
    assert capfd.readouterr().err.count("libpng error") <= 1


def test_truncated_dicom_yields_complete_frames_then_fails(tmp_path):
    px = stack(4)
    path = make_dicom(tmp_path / "tr.dcm", px)
    data = path.read_bytes()
    frame_bytes = px[0].nbytes
    path.write_bytes(data[: len(data) - frame_bytes - 100])  # frames 0 and 1 remain complete
    it = read_frames(path)
    got = []
    with pytest.raises(FrameReadError, match=r"tr\.dcm: frame 2: the pixel data are truncated"):
        for f in it:
            got.append(f)
    np.testing.assert_array_equal(images(got), px[:2])
    with pytest.raises(FrameReadError, match=r"tr\.dcm.*truncated.*\(2 complete\)"):
        probe(path)


def test_a_truncated_compressed_dicom_without_an_offset_table_gives_its_whole_frames(tmp_path):
    """No Basic Offset Table (it is optional): a frame a fragment, each beginning as an RLE
    frame does, so the whole fragments are the whole frames."""
    from pydicom.encaps import encapsulate, generate_frames

    src = make_dicom(tmp_path / "u.dcm", stack(4))
    ds = pydicom.dcmread(src)
    ds.compress(RLELossless)
    frags = list(generate_frames(ds.PixelData, number_of_frames=4))
    ds.PixelData = encapsulate(frags, has_bot=False)
    dst = tmp_path / "nobot.dcm"
    ds.save_as(dst)
    data = dst.read_bytes()
    dst.write_bytes(data[: len(data) - len(frags[-1]) // 2])  # cut inside the last frame
    got = []
    with pytest.raises(FrameReadError, match=r"frame 3: .*end in frame 3 of 4 \(3 complete\)"):
        for f in read_frames(dst):
            got.append(f)
    np.testing.assert_array_equal(images(got), stack(4)[:3])


def test_a_truncated_compressed_dicom_with_an_offset_table_that_does_not_fit_is_not_salvaged(
        tmp_path):
    """A Basic Offset Table whose offsets are 8 bytes off the fragments' starts: the cut file
    raises that it is truncated (the salvage gave frame 1's pixels as frame 0's)."""
    from pydicom.encaps import encapsulate, generate_frames

    src = make_dicom(tmp_path / "u.dcm", stack(4))
    ds = pydicom.dcmread(src)
    ds.compress(RLELossless)
    frags = list(generate_frames(ds.PixelData, number_of_frames=4))
    enc = bytearray(encapsulate(frags))
    n = int.from_bytes(enc[4:8], "little")  # the table: item tag, length, offsets
    for k in range(n // 4):
        off = int.from_bytes(enc[8 + 4 * k:12 + 4 * k], "little")
        enc[8 + 4 * k:12 + 4 * k] = (off + 8).to_bytes(4, "little")
    ds.PixelData = bytes(enc)
    dst = tmp_path / "badbot.dcm"
    ds.save_as(dst)
    data = dst.read_bytes()
    dst.write_bytes(data[: len(data) - 30])
    with pytest.raises(FrameReadError, match=r"badbot\.dcm: the DICOM file is truncated"):
        read_frames(dst)


# (gdcm's writer keeps the spacing as ImagerPixelSpacing only, which the reader warns of)
@pytest.mark.filterwarnings("ignore::coast_vision.frames.PixelSpacingWarning")
@pytest.mark.parametrize("syntax", ["RLE", "JPEGLosslessProcess14_1"])
def test_truncated_compressed_dicom(tmp_path, syntax):
    src = make_dicom(tmp_path / "u.dcm", stack(3))
    dst = tmp_path / "comp.dcm"
    if syntax == "RLE":
        ds = pydicom.dcmread(src)
        ds.compress(RLELossless)
        ds.save_as(dst)
    else:
        gdcm_compress(src, dst, syntax)
    data = dst.read_bytes()
    dst.write_bytes(data[: len(data) - 400])
    # the whole frames are read (pydicom gives up on the file as a whole: every frame of a cine
    # cut short by a copy was lost), then the cut one says so
    got = []
    with pytest.raises(FrameReadError, match=r"comp\.dcm: frame 2: the DICOM file is truncated "
                                             r".*end in frame 2 of 3 \(2 complete\)"):
        for f in read_frames(dst):
            got.append(f)
    np.testing.assert_array_equal(images(got), stack(3)[:2])
    np.testing.assert_array_equal(next(read_frames(dst, frames=1)).image, stack(3)[1])
    with pytest.raises(FrameReadError, match="truncated"):
        probe(dst)
    dst.write_bytes(data[:1000])  # cut in the header's end or the first frame: nothing whole
    with pytest.raises(FrameReadError, match=r"comp\.dcm: the DICOM file is truncated"):
        read_frames(dst)


def test_truncated_in_header_dicom(tmp_path):
    path = make_dicom(tmp_path / "h.dcm", stack(2))
    path.write_bytes(path.read_bytes()[:400])
    with pytest.raises(FrameReadError, match=r"h\.dcm.*(truncated|cannot parse)"):
        list(read_frames(path))


def test_random_bytes_named_dcm(tmp_path):
    (tmp_path / "noise.dcm").write_bytes(np.random.default_rng(1).bytes(4000))
    with pytest.raises(FrameReadError, match=r"noise\.dcm: not a DICOM file"):
        read_frames(tmp_path / "noise.dcm")


def bare_dicom(src: Path, dst: Path, *, implicit: bool) -> Path:
    """``src``'s data set written without Part 10's preamble, "DICM" and file meta (an
    ACR-NEMA-style file), in implicit or explicit VR little endian."""
    from pydicom.filebase import DicomBytesIO
    from pydicom.filewriter import write_dataset

    ds = pydicom.dcmread(src)
    del ds.file_meta
    buf = DicomBytesIO()
    buf.is_little_endian, buf.is_implicit_VR = True, implicit
    write_dataset(buf, ds)
    dst.write_bytes(buf.getvalue())
    return dst


@pytest.mark.parametrize("how", ["no preamble", "bare implicit", "bare explicit"])
def test_dicom_without_preamble_reads_as_with_it(tmp_path, how):
    """A DICOM file without the 128-byte preamble and "DICM" (its file meta first, or a bare
    data set without file meta, as older equipment writes) gives the frames, spacing and times
    of the Part 10 file it was made from; pydicom reads them only when forced, and they were
    refused as "not a DICOM file"."""
    px = stack(3)
    src = make_dicom(tmp_path / "src.dcm", px, PixelSpacing=[0.3, 0.3], FrameTime=40.0)
    dst = tmp_path / "IM_0001"  # no suffix (as a PACS export names them): told by its bytes
    if how == "no preamble":
        data = src.read_bytes()
        assert data[128:132] == b"DICM"
        dst.write_bytes(data[132:])
    else:
        bare_dicom(src, dst, implicit=how == "bare implicit")
    with pytest.raises(pydicom.errors.InvalidDicomError):
        pydicom.dcmread(dst)  # (what made it be refused)
    frames = list(read_frames(dst))
    np.testing.assert_array_equal(images(frames), px)
    assert frames[0].mm_per_px == pytest.approx(0.3)
    assert [f.time_s for f in frames] == pytest.approx([0.0, 0.04, 0.08])
    syntax = dict(probe(dst).details)["transfer syntax"]
    if how == "no preamble":  # its file meta says the syntax
        assert syntax == "Explicit VR Little Endian"
    else:
        assert syntax == (("Implicit" if how == "bare implicit" else "Explicit")
                          + " VR Little Endian (not in the file: the encoding of its elements)")
    # in a folder it is one of the frames, not a skipped "not an image"
    folder = tmp_path / "series"
    folder.mkdir()
    dst.rename(folder / dst.name)
    cv2.imwrite(str(folder / "z.png"), px[0])
    assert len(list(read_frames(folder))) == 4


def test_bare_dicom_with_compressed_pixels_says_why_it_cannot_be_read(tmp_path):
    """Without file meta, compressed pixel data do not say their codec: a clear refusal."""
    src = make_dicom(tmp_path / "u.dcm", stack(2))
    ds = pydicom.dcmread(src)
    ds.compress(RLELossless)
    ds.save_as(tmp_path / "rle.dcm")
    bare = bare_dicom(tmp_path / "rle.dcm", tmp_path / "bare.dcm", implicit=False)
    with pytest.raises(FrameReadError, match=r"bare\.dcm: the DICOM file does not say its "
                       r"transfer syntax .* compressed, so their codec cannot be told"):
        list(read_frames(bare))


def test_bytes_that_begin_like_a_dicom_element_but_are_not_one(tmp_path):
    """A head that looks like a bare data set's first element, then garbage: a FrameReadError
    (no pydicom exception, no traceback), which says the file has no preamble."""
    rng = np.random.default_rng(5)
    path = tmp_path / "odd.dcm"
    path.write_bytes(b"\x08\x00\x05\x00CS\x0a\x00ISO_IR 100" + rng.bytes(300))
    with pytest.raises(FrameReadError, match=r"odd\.dcm: the DICOM file has no pixel data .*no "
                       r"Part 10 preamble either: it may not be a DICOM file at all"):
        list(read_frames(path))


def test_binary_files_that_begin_02_00_or_08_00_are_not_taken_for_dicom(tmp_path):
    """The bare-data-set sniffer wants a VR after the tag, or in implicit VR a second element
    of group 0008 after the first: a binary file whose first words are 2, 16 (a version and a
    count) or a raw dark frame beginning 2, 0, 0, 0 was taken for a DICOM file and, in a
    folder, became a frame that failed instead of a file skipped."""
    import struct

    from coast_vision.frames import _bare_dicom_head

    heads = [struct.pack("<II", 2, 16), struct.pack("<8H", 2, 0, 0, 0, 5, 7, 9, 11),
             struct.pack("<4I", 8, 16, 3, 4), struct.pack("<4I", 8, 6, 0, 0)]
    for head in heads:
        assert not _bare_dicom_head(head + bytes(124)), head
    folder = tmp_path / "f"
    folder.mkdir()
    cv2.imwrite(str(folder / "a.png"), stack(1)[0])
    (folder / "track.bin").write_bytes(heads[0] + bytes(1024))
    with pytest.warns(FrameReadWarning, match=r"track\.bin: skipped: not an image file"):
        assert len(list(read_frames(folder))) == 1


def test_a_truncated_compressed_dicom_without_a_preamble_gives_its_whole_frames(tmp_path):
    """The salvage of a cut compressed file works without the preamble too (it read no frame:
    the salvage's header read was not forced)."""
    px = stack(3)
    src = make_dicom(tmp_path / "u.dcm", px)
    ds = pydicom.dcmread(src)
    ds.compress(RLELossless)
    ds.save_as(tmp_path / "rle.dcm")
    data = (tmp_path / "rle.dcm").read_bytes()[132:]  # no preamble, "DICM"
    cut = tmp_path / "cut.dcm"
    cut.write_bytes(data[:-200])
    items = list(read_frames(cut, on_error="yield"))
    assert [(type(it).__name__, it.index) for it in items] == [
        ("Frame", 0), ("Frame", 1), ("FrameReadError", 2)]
    np.testing.assert_array_equal(items[1].image, px[1])


def test_a_header_element_that_does_not_parse_is_a_frame_read_error(tmp_path):
    """A corrupt VR (pydicom's NotImplementedError when the element is read) is a
    FrameReadError that says so, with or without the preamble: it was a traceback, and one
    such file ended a whole batch."""
    src = make_dicom(tmp_path / "a.dcm", stack(2), FrameTime=40.0)
    data = src.read_bytes()
    at = data.find(b"\x18\x00\x63\x10DS")  # (0018,1063) Frame Time, VR DS
    bad = data[:at + 4] + b"DF" + data[at + 6:]
    (tmp_path / "vr.dcm").write_bytes(bad)
    (tmp_path / "vr_bare").write_bytes(bad[132:])
    for name in ("vr.dcm", "vr_bare"):
        with pytest.raises(FrameReadError, match=name + r": cannot read the DICOM file's header "
                           r"\(NotImplementedError: Unknown Value Representation 'DF'"):
            probe(tmp_path / name)


def test_dicom_without_pixel_data(tmp_path):
    meta = FileMetaDataset()
    meta.TransferSyntaxUID = ExplicitVRLittleEndian
    meta.MediaStorageSOPClassUID = "1.2.840.10008.5.1.4.1.1.88.11"  # Basic Text SR
    meta.MediaStorageSOPInstanceUID = generate_uid()
    ds = Dataset()
    ds.file_meta = meta
    ds.SOPClassUID = meta.MediaStorageSOPClassUID
    ds.SOPInstanceUID = meta.MediaStorageSOPInstanceUID
    ds.Modality = "SR"
    ds.save_as(tmp_path / "report.dcm", enforce_file_format=True)
    with pytest.raises(FrameReadError, match=r"report\.dcm: the DICOM file has no pixel data"):
        read_frames(tmp_path / "report.dcm")
    with pytest.raises(FrameReadError, match="no pixel data"):
        probe(tmp_path / "report.dcm")


def test_missing_empty_and_unknown_files(tmp_path):
    with pytest.raises(FrameReadError, match="no such file"):
        read_frames(tmp_path / "nope.png")
    (tmp_path / "zero.png").write_bytes(b"")
    with pytest.raises(FrameReadError, match=r"zero\.png.*empty"):
        read_frames(tmp_path / "zero.png")
    (tmp_path / "data.xyz").write_bytes(b"hello world")
    with pytest.raises(FrameReadError, match=r"unknown file type '\.xyz'"):
        read_frames(tmp_path / "data.xyz")
    (tmp_path / "fake.png").write_bytes(b"GIF89a" + bytes(100))
    with pytest.raises(FrameReadError, match=r"fake\.png.*not a PNG"):
        list(read_frames(tmp_path / "fake.png"))
    assert issubclass(FrameReadError, CoastError)


def test_probe_does_not_decode_dicom_frames(tmp_path, monkeypatch):
    from coast_vision import frames as frames_mod

    path = make_dicom(tmp_path / "big.dcm", stack(30), FrameTime=33.3)

    def boom(self, index):
        raise AssertionError("probe decoded a frame")

    monkeypatch.setattr(frames_mod._DicomReader, "_decode", boom)
    info = probe(path)
    assert (info.frames, info.width, info.height, info.dtype) == (30, 56, 40, "uint8")


# ---------------------------------------------------------------------------------------------
# Video and live devices
# ---------------------------------------------------------------------------------------------


def write_video(path: Path, n: int = 8, fps: float = 12.5) -> np.ndarray:
    """A colour MJPG video whose frame i has a bright bar at x = 8 + 6 i (gray truth returned)."""
    h, w = 48, 80
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), fps, (w, h))
    if not writer.isOpened():
        pytest.skip("OpenCV cannot write MJPG video here")
    truth = np.zeros((n, h, w), np.uint8)
    for i in range(n):
        img = np.full((h, w, 3), 40, np.uint8)
        img[:, 8 + 6 * i : 14 + 6 * i] = (200, 220, 240)
        truth[i] = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
        writer.write(img)
    writer.release()
    return truth


def bar_x(img: np.ndarray) -> float:
    """Centre (x, pixels) of the bright vertical bar."""
    col = img.astype(float).mean(axis=0)
    return float(np.flatnonzero(col > 0.5 * (col.min() + col.max())).mean())


def test_video_frames_times_and_selection(tmp_path):
    path = tmp_path / "clip.avi"
    truth = write_video(path)
    info = probe(path)
    assert (info.frames, info.width, info.height, info.dtype) == (8, 80, 48, "uint8")
    assert info.frame_time_s == pytest.approx(1 / 12.5)
    frames = list(read_frames(path))
    assert len(frames) == 8 and frames[0].image.ndim == 2
    assert [f.time_s for f in frames] == pytest.approx(np.arange(8) / 12.5)
    assert frames[0].time_source == "fps"
    for f, t in zip(frames, truth, strict=True):
        assert abs(bar_x(f.image) - bar_x(t)) <= 1
        assert np.abs(f.image.astype(int) - t.astype(int)).mean() < 4
    picked = list(read_frames(path, frames=[5, 2, 6]))  # going back re-opens the video
    assert [f.index for f in picked] == [5, 2, 6]
    assert [bar_x(f.image) for f in picked] == pytest.approx(
        [bar_x(truth[i]) for i in (5, 2, 6)], abs=1
    )
    with pytest.raises(FrameReadError, match=r"clip\.avi: frame 20 requested but the video ended"):
        list(read_frames(path, frames=20))


def test_truncated_video_warns_about_missing_frames(tmp_path):
    path = tmp_path / "cut.avi"
    write_video(path, n=30)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.warns(FrameReadWarning, match=r"cut\.avi: the video ended after \d+ of the 30"):
        frames = list(read_frames(path))
    assert 1 <= len(frames) < 30


def test_unreadable_video(tmp_path):
    (tmp_path / "broken.avi").write_bytes(np.random.default_rng(2).bytes(3000))
    with pytest.raises(FrameReadError, match=r"broken\.avi.*cannot open this video"):
        read_frames(tmp_path / "broken.avi")


class FakeCapture:
    """Stands in for cv2.VideoCapture(N): a device that yields ``limit`` synthetic BGR frames."""

    opened_with: list = []
    limit = 1000
    available = True

    def __init__(self, device):
        FakeCapture.opened_with.append(device)
        self.i = 0
        self.released = False

    def isOpened(self):  # noqa: N802 - OpenCV's name
        return self.available and isinstance(self.opened_with[-1], int)

    def get(self, prop):
        return {cv2.CAP_PROP_FPS: 30.0, cv2.CAP_PROP_FRAME_WIDTH: 32}.get(prop, 0.0)

    def read(self):
        if self.i >= self.limit:
            return False, None
        img = np.full((24, 32, 3), self.i % 256, np.uint8)
        self.i += 1
        return True, img

    def grab(self):
        ok, _ = self.read()
        return ok

    def release(self):
        self.released = True


@pytest.fixture
def fake_camera(monkeypatch):
    FakeCapture.opened_with = []
    FakeCapture.limit = 1000
    FakeCapture.available = True
    monkeypatch.setattr(cv2, "VideoCapture", FakeCapture)
    return FakeCapture


def test_camera_source(fake_camera):
    frames = list(read_frames("camera:1", frames=slice(0, 5)))
    assert fake_camera.opened_with == [1]
    assert [f.index for f in frames] == [0, 1, 2, 3, 4]
    assert [int(f.image[0, 0]) for f in frames] == [0, 1, 2, 3, 4]
    assert frames[0].image.shape == (24, 32) and frames[0].source == "camera:1"
    assert frames[0].time_source == "clock" and frames[0].time_s == 0.0
    assert all(b.time_s >= a.time_s for a, b in zip(frames, frames[1:], strict=False))
    picked = list(read_frames("camera:0", frames=[2, 7]))
    assert [int(f.image[0, 0]) for f in picked] == [2, 7]
    info = probe("camera:0")
    assert info.frames is None and (info.width, info.height) == (32, 24)
    assert info.frame_time_s == pytest.approx(1 / 30)
    # frames=None streams until the device stops: take a few lazily
    stream = read_frames("camera:0")
    assert [next(stream).index for _ in range(3)] == [0, 1, 2]
    stream.close()


def test_camera_errors(fake_camera):
    with pytest.raises(FrameReadError, match="camera:N with N a device number"):
        read_frames("camera:front")
    fake_camera.available = False
    with pytest.raises(FrameReadError, match="camera:3: cannot open video device 3"):
        read_frames("camera:3")
    fake_camera.available = True
    with pytest.raises(FrameReadError, match="forward only"):
        read_frames("camera:0", frames=[3, 1])
    with pytest.raises(FrameReadError, match="negative"):
        read_frames("camera:0", frames=-1)
    fake_camera.limit = 2
    with pytest.raises(FrameReadError, match="stopped delivering frames after 2"):
        list(read_frames("camera:0", frames=slice(0, 5)))


# ---------------------------------------------------------------------------------------------
# Windowing
# ---------------------------------------------------------------------------------------------


def test_to_uint8_passes_uint8_through():
    img = stack(1)[0]
    assert to_uint8(img) is img
    assert to_uint8(img, window=(10, 5)) is img


def test_to_uint8_dicom_window_known_answer():
    img = np.array([[0, 900, 1000, 1100, 4000]], np.uint16)
    out = to_uint8(img, window=(1000.5, 201))
    # DICOM linear VOI: y = ((x - (c - 0.5)) / (w - 1) + 0.5) * 255
    expected = np.clip(np.rint(((img - 1000.0) / 200.0 + 0.5) * 255), 0, 255)
    np.testing.assert_array_equal(out, expected)
    assert out.dtype == np.uint8
    with pytest.raises(ValueError, match="window width"):
        to_uint8(img, window=(100, 0))


def test_to_uint8_percentiles_ignore_hot_pixels():
    rng = np.random.default_rng(7)
    img = rng.integers(1000, 3000, (100, 100)).astype(np.uint16)
    img[0, :5] = 65535  # hot pixels
    img[1, :5] = 0  # dead pixels
    out = to_uint8(img)
    assert out[0, 0] == 255 and out[1, 0] == 0
    body = out[2:]
    assert body.min() <= 2 and body.max() >= 253  # contrast not flattened by the outliers
    # monotone: order of values is kept
    flat = img[2:].ravel()
    order = np.argsort(flat, kind="stable")
    assert np.all(np.diff(body.ravel()[order].astype(int)) >= 0)


def test_to_uint8_edge_cases():
    assert not to_uint8(np.full((4, 4), 7, np.uint16)).any()
    f = np.array([[0.0, np.nan, 1.0, 0.5]], np.float32)
    out = to_uint8(f)
    assert out[0, 1] == 0 and out[0, 2] == 255 and out[0, 0] == 0
    assert to_uint8(np.array([[True, False]])).tolist() == [[255, 0]]
    with pytest.raises(ValueError):
        to_uint8(np.zeros((2, 2, 2, 2)))


def test_result_types_to_dict(tmp_path):
    path = make_dicom(tmp_path / "d.dcm", stack(2), PixelSpacing=[0.3, 0.3], FrameTime=50)
    (f,) = read_frames(path, frames=1)
    assert isinstance(f, Frame)
    d = f.to_dict()
    assert "image" not in d
    assert d["index"] == 1 and d["time_s"] == pytest.approx(0.05) and d["mm_per_px"] == 0.3
    assert (d["width"], d["height"], d["dtype"]) == (56, 40, "uint8")
    info = probe(path)
    assert isinstance(info, SourceInfo)
    assert list(info.to_dict()) == [
        "frames",
        "width",
        "height",
        "dtype",
        "mm_per_px",
        "mm_per_px_source",
        "frame_time_s",
        "modality",
    ]


# ---------------------------------------------------------------------------------------------
# The real XA phantom files
# ---------------------------------------------------------------------------------------------


@needs_real
@pytest.mark.parametrize("name, n, spacing", [("IM6.dcm", 9, 0.2995), ("IM8.dcm", 8, 0.2882)])
def test_real_xa_files(name, n, spacing):
    path = REAL / name
    info = probe(path)
    assert (info.frames, info.width, info.height, info.dtype) == (n, 512, 512, "uint8")
    assert info.mm_per_px == pytest.approx(spacing, abs=5e-5)
    assert info.mm_per_px_source == ISO
    assert info.frame_time_s == pytest.approx(0.0667, abs=1e-4)
    assert info.modality == "XA"
    frames = list(read_frames(path))
    assert len(frames) == n
    assert all(f.image.shape == (512, 512) and f.image.dtype == np.uint8 for f in frames)
    assert frames[-1].time_s == pytest.approx((n - 1) * 0.0666667)
    ref = pydicom.dcmread(path).pixel_array
    np.testing.assert_array_equal(images(frames), ref)


@needs_real
def test_real_file_decoder_missing_message(monkeypatch):
    from pydicom.pixels import get_decoder

    ts = pydicom.dcmread(REAL / "IM6.dcm", stop_before_pixels=True).file_meta.TransferSyntaxUID
    monkeypatch.setattr(get_decoder(ts), "_available", {})
    with pytest.raises(DecoderMissingError, match=r"IM6\.dcm.*JPEG Lossless.*python-gdcm"):
        probe(REAL / "IM6.dcm")


@pytest.mark.parametrize("dtype", [np.uint16, np.int16])
def test_to_uint8_lookup_table_path_equals_float_formula(dtype):
    """The 16-bit fast path (histogram percentiles + LUT) gives the float path's exact bytes."""
    rng = np.random.default_rng(11)
    info = np.iinfo(dtype)
    for n, lo, hi in [(5000, info.min, info.max), (3000, 200, 260), (7, 0, 3)]:
        img = rng.integers(lo, hi, (1, n), endpoint=True).astype(dtype)
        as_float = img.astype(np.float64)
        np.testing.assert_array_equal(to_uint8(img), to_uint8(as_float))
        p_lo, p_hi = np.percentile(as_float, [0.5, 99.5])
        if p_hi > p_lo:
            expected = np.clip(np.rint((as_float - p_lo) * (255.0 / (p_hi - p_lo))), 0, 255)
            np.testing.assert_array_equal(to_uint8(img), expected.astype(np.uint8))
        win = (float(img.mean()), 40.0)
        np.testing.assert_array_equal(to_uint8(img, window=win), to_uint8(as_float, window=win))


def test_a_channels_first_array_is_said_to_be_one():
    """(3, H, W): the message named 640 colour channels and nothing else."""
    from coast_vision.errors import FrameReadError
    from coast_vision.frames import to_uint8

    with pytest.raises(FrameReadError, match=r"shape \(3, 64, 640\).*channels first\? .*"
                                             r"np\.moveaxis\(img, 0, -1\)"):
        to_uint8(np.zeros((3, 64, 640), np.uint16))


def test_a_negative_index_past_a_video_s_start_says_its_length(tmp_path):
    """-20 of an 8-frame video: the container's count and the valid indices (it said negative
    indices need a source of known length, which the video has)."""
    path = tmp_path / "clip.avi"
    write_video(path)
    with pytest.raises(FrameReadError, match=r"frame -20 requested but .*clip\.avi has about 8 "
                                             r"frame\(s\).*-1 to -8"):
        list(read_frames(path, frames=-20))
    assert bar_x(next(read_frames(path, frames=-8)).image) == pytest.approx(10.5, abs=1.0)


def test_a_folder_s_info_names_the_files_that_will_not_read(tmp_path):
    """A cut PNG and a DICOM named .png among good frames: probe counts their indices, as
    reading keeps them (skipped with a warning), and names them, told from their first and
    last bytes without decoding (it said 4 frames and nothing about the two)."""
    px = stack(4)
    for i in range(4):
        cv2.imwrite(str(tmp_path / f"im{i}.png"), px[i])
    data = (tmp_path / "im1.png").read_bytes()
    (tmp_path / "im1.png").write_bytes(data[: len(data) // 2])
    make_dicom(tmp_path / "d.dcm", px[:1])
    (tmp_path / "d.dcm").rename(tmp_path / "im3.png")
    info = probe(tmp_path)
    assert info.frames == 4
    said = dict(info.details)["will not read"]
    assert said.startswith("2 file(s)") and "im1.png" in said and "im3.png" in said
    with pytest.warns(FrameReadWarning):
        got = list(read_frames(tmp_path))
    assert [f.index for f in got] == [0, 2]


def test_an_image_of_another_format_under_a_jpeg_name_is_read_as_opencv_finds_it(tmp_path):
    """A WebP saved as .jpg decodes (OpenCV reads by content); the end checks of a JPEG do
    not refuse it for having no JPEG signature."""
    rng = np.random.default_rng(4)
    px = rng.integers(0, 256, (40, 60), dtype=np.uint8)
    ok, buf = cv2.imencode(".webp", px, [cv2.IMWRITE_WEBP_QUALITY, 101])
    if not ok:
        pytest.skip("OpenCV has no WebP encoder here")
    path = tmp_path / "photo.jpg"
    path.write_bytes(buf.tobytes())
    (f,) = read_frames(path)
    np.testing.assert_array_equal(f.image, px)


def test_frames_carry_what_their_file_s_spacing_warned_of(tmp_path):
    """Only ImagerPixelSpacing: each frame's ``warnings`` holds the detector warning (as
    PixelSpacingWarning says it), also the second file of a folder, where the Python warning
    is given once; a frame with PixelSpacing has none."""
    px = stack(2)
    make_dicom(tmp_path / "a.dcm", px, ImagerPixelSpacing=[0.4, 0.4])
    make_dicom(tmp_path / "b.dcm", px, ImagerPixelSpacing=[0.4, 0.4])
    with pytest.warns(PixelSpacingWarning, match="only ImagerPixelSpacing"):
        frames = list(read_frames(tmp_path))
    assert len(frames) == 4
    for f in frames:
        (w,) = f.warnings
        assert "only ImagerPixelSpacing (0.4 mm)" in w and "said once" not in w
        assert Path(f.source).name in w
    (tmp_path / "p").mkdir()
    plain = make_dicom(tmp_path / "p" / "c.dcm", px, PixelSpacing=[0.2, 0.2])
    assert all(f.warnings == () for f in read_frames(plain))
