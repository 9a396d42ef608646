"""Atomic writes: a failed write leaves the old file and no temporary behind."""

from __future__ import annotations

import json

import numpy as np
import pytest

from coast_vision.io import atomic_write, write_image_atomic, write_json_atomic, write_text_atomic


def test_atomic_write_replaces_on_success(tmp_path):
    p = tmp_path / "sub" / "out.txt"
    write_text_atomic(p, "first")
    write_text_atomic(p, "second")
    assert p.read_text() == "second"
    assert [f.name for f in p.parent.iterdir()] == ["out.txt"]


def test_atomic_write_keeps_old_file_on_failure(tmp_path):
    p = tmp_path / "out.csv"
    p.write_text("old content")
    with pytest.raises(RuntimeError), atomic_write(p) as fh:
        fh.write("half a fi")
        raise RuntimeError("disk on fire")
    assert p.read_text() == "old content"
    assert [f.name for f in tmp_path.iterdir()] == ["out.csv"]


def test_atomic_write_rejects_append_mode(tmp_path):
    with pytest.raises(ValueError, match="mode"), atomic_write(tmp_path / "x", "a"):
        pass


def test_json_and_image_round_trip(tmp_path):
    import cv2

    write_json_atomic(tmp_path / "a.json", {"delta_mm": 159.6})
    assert json.loads((tmp_path / "a.json").read_text()) == {"delta_mm": 159.6}
    img = (np.arange(64 * 48) % 251).astype(np.uint8).reshape(48, 64)
    write_image_atomic(tmp_path / "a.png", img)
    assert np.array_equal(cv2.imread(str(tmp_path / "a.png"), cv2.IMREAD_UNCHANGED), img)


def test_atomic_write_gives_ordinary_permissions(tmp_path):
    import os

    p = tmp_path / "plan.csv"
    write_text_atomic(p, "t_s\n")
    mask = os.umask(0o022)
    os.umask(mask)
    assert (p.stat().st_mode & 0o777) == (0o666 & ~mask)


def test_atomic_write_under_a_file_names_it_not_the_temporary_file(tmp_path):
    """A destination whose folder is a file: an OSError that says so (it named the temporary
    file ``.x.png.<random>.tmp``, which the user never chose)."""
    (tmp_path / "afile").write_text("x")
    with pytest.raises(OSError, match=r"afile is a file, not a folder") as ei:
        with atomic_write(tmp_path / "afile" / "deeper" / "x.png", "wb") as fh:
            fh.write(b"x")
    assert ".tmp" not in str(ei.value)


def test_a_folder_without_write_permission_is_refused_and_named(read_only_folder):
    from coast_vision.io import OutputWriteError, check_output_paths

    ro = read_only_folder
    for target in (ro / "p.csv", ro / "not" / "yet" / "p.csv"):  # its nearest existing folder
        with pytest.raises(OutputWriteError) as ei:
            check_output_paths([read_only_folder.parent / "fine.csv", target])
        assert str(ei.value) == f"cannot write {target}: no permission to write in {ro}"


def test_atomic_write_in_a_folder_without_permission_names_the_folder(read_only_folder):
    """The reason and the folder, not the temporary file's name; nothing left in it."""
    with pytest.raises(OSError) as ei:
        write_text_atomic(read_only_folder / "plan.csv", "t_s\n")
    assert str(ei.value) == f"Permission denied (the folder {read_only_folder})"
    assert list(read_only_folder.iterdir()) == []


def test_write_outputs_leaves_no_file_nor_folder_it_made_when_one_cannot_be_written(tmp_path):
    """The second file's place is taken by a folder: neither file stays, nor the folders made
    for the first (the callers removed them one by one, or not at all)."""
    from coast_vision.errors import OutputWriteError
    from coast_vision.io import write_outputs

    (tmp_path / "keep").mkdir()
    (tmp_path / "keep" / "b.txt").mkdir()  # in the way of the second file
    with pytest.raises(OutputWriteError, match="a folder of that name is in the way"):
        write_outputs([(tmp_path / "new" / "deep" / "a.txt", b"a"),
                       (tmp_path / "keep" / "b.txt", b"b")])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep"]
    write_outputs([(tmp_path / "new" / "deep" / "a.txt", b"a")])
    assert (tmp_path / "new" / "deep" / "a.txt").read_bytes() == b"a"


def test_render_to_bytes_gives_every_file_the_writer_made():
    from coast_vision.io import render_to_bytes

    def draw(d):
        (d / "a.png").write_bytes(b"png")
        (d / "report").mkdir()
        (d / "report" / "fit.json").write_text("{}")

    assert render_to_bytes(draw) == {"a.png": b"png", "report/fit.json": b"{}"}


def test_pngs_this_package_writes_say_so_and_decode_the_same(tmp_path):
    """write_image_atomic tags a PNG (Software = coast-vision, a tEXt chunk after IHDR) that
    decodes to the same pixels; an untagged PNG, a JPEG and a text file are not ours; a
    matplotlib PNG saved with figure_metadata is."""
    import cv2
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from coast_vision.io import figure_metadata, is_tagged_png, save_figure_atomic

    rng = np.random.default_rng(2)
    img = rng.integers(0, 256, (37, 53, 3), dtype=np.uint8)
    write_image_atomic(tmp_path / "a.png", img)
    np.testing.assert_array_equal(cv2.imread(str(tmp_path / "a.png")), img)
    assert is_tagged_png(tmp_path / "a.png")
    cv2.imwrite(str(tmp_path / "plain.png"), img)
    write_image_atomic(tmp_path / "a.jpg", img)
    (tmp_path / "t.png").write_text("not a png")
    assert not any(is_tagged_png(tmp_path / n) for n in ("plain.png", "a.jpg", "t.png", "none"))
    fig = plt.figure()
    save_figure_atomic(fig, tmp_path / "f.png")
    plt.close(fig)
    assert is_tagged_png(tmp_path / "f.png")
    assert figure_metadata("pdf") == {}


def test_check_output_paths_refuses_one_file_given_twice(tmp_path):
    from coast_vision.errors import OutputWriteError
    from coast_vision.io import check_output_paths

    check_output_paths([tmp_path / "a.csv", tmp_path / "a.png"])
    with pytest.raises(OutputWriteError, match=r"two of this command's outputs are that file"):
        check_output_paths([tmp_path / "a.csv", tmp_path / "sub" / ".." / "a.csv"])
