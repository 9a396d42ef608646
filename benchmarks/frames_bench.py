"""Frame ingestion speed against plain library calls, measured in the same run.

Run: ``python benchmarks/frames_bench.py`` (about half a minute). Prints one table: for each case
the median time of ``coast_vision.frames`` and of a baseline doing the same work with pydicom /
OpenCV directly, their ratio, and the target ratio.

Cases
-----
dicom-jpegls   read all frames of a JPEG Lossless multi-frame (the real IM6.dcm when present, else
               a synthetic 20-frame 512x512 file compressed with gdcm); baseline
               ``pydicom.dcmread(p).pixel_array``.                     target ratio <= 1.3
dicom-probe    ``probe`` of a 200-frame uncompressed 512x512 16-bit file against decoding it all;
               shows that probe reads the header only.                  target ratio <= 0.05
tiff-stack     all pages of a 200-page 256x256 16-bit TIFF; baseline ``cv2.imreadmulti``.
                                                                        target ratio <= 1.5
video-mjpg     all frames of a 150-frame 640x480 MJPG AVI, gray; baseline a cv2.VideoCapture
               loop with cvtColor.                                      target ratio <= 1.2
to_uint8       1024x1024 uint16 percentile windowing; baseline np.percentile + scale + clip.
                                                                        target ratio <= 1.5
"""

from __future__ import annotations

import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
import pydicom
from pydicom.dataset import Dataset, FileMetaDataset
from pydicom.uid import ExplicitVRLittleEndian, XRayAngiographicImageStorage, generate_uid

from coast_vision.frames import probe, read_frames, to_uint8


def median_time(fn, repeats: int = 5) -> float:
    fn()  # warm-up (imports, caches)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def write_dicom(path: Path, px: np.ndarray) -> Path:
    meta = FileMetaDataset()
    meta.TransferSyntaxUID = ExplicitVRLittleEndian
    meta.MediaStorageSOPClassUID = XRayAngiographicImageStorage
    meta.MediaStorageSOPInstanceUID = generate_uid()
    ds = Dataset()
    ds.file_meta = meta
    ds.SOPClassUID = XRayAngiographicImageStorage
    ds.SOPInstanceUID = meta.MediaStorageSOPInstanceUID
    ds.Modality = "XA"
    ds.Rows, ds.Columns = px.shape[1:]
    ds.NumberOfFrames = px.shape[0]
    ds.SamplesPerPixel = 1
    ds.PhotometricInterpretation = "MONOCHROME2"
    bits = px.dtype.itemsize * 8
    ds.BitsAllocated, ds.BitsStored, ds.HighBit, ds.PixelRepresentation = bits, bits, bits - 1, 0
    ds.ImagerPixelSpacing = [0.39, 0.39]
    ds.EstimatedRadiographicMagnificationFactor = 1.3
    ds.FrameTime = 66.7
    ds.PixelData = px.tobytes()
    ds.save_as(path, enforce_file_format=True)
    return path


def gdcm_jpeg_lossless(src: Path, dst: Path) -> Path:
    import gdcm

    reader = gdcm.ImageReader()
    reader.SetFileName(str(src))
    assert reader.Read()
    change = gdcm.ImageChangeTransferSyntax()
    change.SetTransferSyntax(gdcm.TransferSyntax(gdcm.TransferSyntax.JPEGLosslessProcess14_1))
    change.SetInput(reader.GetImage())
    assert change.Change()
    writer = gdcm.ImageWriter()
    writer.SetFileName(str(dst))
    writer.SetFile(reader.GetFile())
    writer.SetImage(change.GetOutput())
    assert writer.Write()
    return dst


def smooth_stack(n: int, h: int, w: int, dtype, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    top = np.iinfo(dtype).max
    yy, xx = np.mgrid[0:h, 0:w]
    base = (0.5 + 0.3 * np.sin(xx / 17.0) * np.cos(yy / 23.0)) * top
    out = np.empty((n, h, w), dtype)
    for i in range(n):
        out[i] = np.clip(base + rng.normal(0, 0.01 * top, (h, w)) + i, 0, top)
    return out


def real_im6() -> Path | None:
    env = os.environ.get("COAST_REAL_IMAGES")
    root = Path(env) if env else Path(__file__).resolve().parents[2] / "shared" / "real_images"
    p = root / "xa_phantom_vukicevic2018" / "IM6.dcm"
    return p if p.is_file() else None


def main() -> int:
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)

        # dicom-jpegls --------------------------------------------------------------------
        jl = real_im6()
        label = "IM6.dcm (real, 9x512x512)"
        if jl is None:
            src = write_dicom(tmp / "u8.dcm", smooth_stack(20, 512, 512, np.uint8))
            jl = gdcm_jpeg_lossless(src, tmp / "jl.dcm")
            label = "synthetic 20x512x512"
        ours = median_time(lambda: [f.image for f in read_frames(jl)])
        base = median_time(lambda: pydicom.dcmread(jl).pixel_array)
        rows.append(("dicom-jpegls", label, ours, base, 1.3))

        # dicom-probe --------------------------------------------------------------------
        big = write_dicom(tmp / "big.dcm", smooth_stack(200, 512, 512, np.uint16))
        ours = median_time(lambda: probe(big))
        base = median_time(lambda: pydicom.dcmread(big).pixel_array, repeats=3)
        rows.append(("dicom-probe", "200x512x512 uint16 native", ours, base, 0.05))

        # tiff-stack ----------------------------------------------------------------------
        tif = tmp / "stack.tif"
        cv2.imwritemulti(str(tif), list(smooth_stack(200, 256, 256, np.uint16)))
        ours = median_time(lambda: [f.image for f in read_frames(tif)])
        base = median_time(lambda: cv2.imreadmulti(str(tif), flags=cv2.IMREAD_UNCHANGED))
        rows.append(("tiff-stack", "200x256x256 uint16", ours, base, 1.5))

        # video-mjpg ----------------------------------------------------------------------
        vid = tmp / "clip.avi"
        writer = cv2.VideoWriter(str(vid), cv2.VideoWriter_fourcc(*"MJPG"), 25.0, (640, 480))
        frames8 = smooth_stack(150, 480, 640, np.uint8)
        for f in frames8:
            writer.write(cv2.cvtColor(f, cv2.COLOR_GRAY2BGR))
        writer.release()

        def raw_video():
            cap = cv2.VideoCapture(str(vid))
            out = []
            while True:
                ok, img = cap.read()
                if not ok:
                    break
                out.append(cv2.cvtColor(img, cv2.COLOR_BGR2GRAY))
            cap.release()
            return out

        ours = median_time(lambda: [f.image for f in read_frames(vid)], repeats=3)
        base = median_time(raw_video, repeats=3)
        rows.append(("video-mjpg", "150x640x480 MJPG", ours, base, 1.2))

        # to_uint8 ------------------------------------------------------------------------
        img16 = smooth_stack(1, 1024, 1024, np.uint16)[0]

        def naive():
            lo, hi = np.percentile(img16, [0.5, 99.5])
            return np.clip((img16.astype(np.float64) - lo) * (255.0 / (hi - lo)), 0, 255).astype(
                np.uint8
            )

        ours = median_time(lambda: to_uint8(img16), repeats=7)
        base = median_time(naive, repeats=7)
        rows.append(("to_uint8", "1024x1024 uint16", ours, base, 1.5))

    print(
        f"OpenCV threads: {cv2.getNumThreads()}  (cv2 {cv2.__version__}, pydicom "
        f"{pydicom.__version__}, numpy {np.__version__}, {os.cpu_count()} CPUs)"
    )
    print(f"{'case':<13} {'data':<28} {'ours ms':>9} {'base ms':>9} {'ratio':>7} {'target':>7}  ok")
    all_ok = True
    for name, data, ours, base, target in rows:
        ratio = ours / base
        ok = ratio <= target
        all_ok &= ok
        print(
            f"{name:<13} {data:<28} {ours * 1e3:9.2f} {base * 1e3:9.2f} {ratio:7.3f} "
            f"{'<=' + format(target, 'g'):>7}  {'yes' if ok else 'NO'}"
        )
    return 0 if all_ok else 1


if __name__ == "__main__":
    sys.exit(main())
