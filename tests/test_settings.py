"""Settings from recipe tables: defaults, coercion, unknown keys named."""

from __future__ import annotations

from dataclasses import dataclass

import pytest

from coast_vision.errors import SettingsError
from coast_vision.settings import load_toml, settings_from_mapping


@dataclass(frozen=True)
class _Demo:
    canny_low: float = 30.0
    min_chain_px: int = 40
    roi: tuple = (0, 0, 10, 10)
    mode: str = "auto"


def test_defaults_and_overrides():
    s = settings_from_mapping(_Demo, {"canny_low": 12, "roi": [1, 2, 3, 4]})
    assert s == _Demo(canny_low=12.0, roi=(1, 2, 3, 4))
    assert isinstance(s.canny_low, float)
    assert settings_from_mapping(_Demo, None) == _Demo()


def test_unknown_key_lists_valid_ones():
    with pytest.raises(SettingsError, match=r"canny_hgh.*valid keys are: canny_low"):
        settings_from_mapping(_Demo, {"canny_hgh": 1.0}, where="recipe [walls]")


def test_wrong_type_is_named_as_toml_writes_it_and_where_it_came_from():
    with pytest.raises(SettingsError, match=r"min_chain_px must be a whole number, got 'forty' "
                                            r"\(in r.toml \[walls\]\)"):
        settings_from_mapping(_Demo, {"min_chain_px": "forty"}, where="r.toml [walls]")
    with pytest.raises(SettingsError, match=r"roi must be a list \(e.g. \[0, 0\]\), got 2"):
        settings_from_mapping(_Demo, {"roi": 2})
    with pytest.raises(SettingsError, match=r"roi must be a list .*got \[1, 'x'\]"):
        settings_from_mapping(_Demo, {"roi": [1, "x"]})


def test_wall_settings_out_of_range_are_refused_with_where_they_came_from():
    """A value the stage cannot work with is a SettingsError naming the key, the range and the
    recipe (a 0 max_points_per_wall raised an OverflowError in the stage; refine_iterations -1
    and vessel_fraction 2 were taken); whole numbers are taken for a list of floats."""
    from coast_vision.walls import WallSettings

    for key, value, said in (("max_points_per_wall", 0, ">= 1"),
                             ("max_points_per_wall", 40, "at least min_line_points"),
                             ("refine_iterations", -1, "1-20"),
                             ("vessel_fraction", 2.0, r"a fraction in \(0, 1\]"),
                             ("heading_tolerance_deg", 90.0, r"in \(0, 45\) deg"),
                             ("min_arc_points", 2, ">= 5"),
                             ("blur_sigma_px", float("nan"), ">= 0 px")):
        with pytest.raises(SettingsError, match=rf"WallSettings.{key} must be.*{said}.*"
                                                r"\(in t.toml \[walls\]\)"):
            settings_from_mapping(WallSettings, {key: value}, where="t.toml [walls]")
    s = settings_from_mapping(WallSettings, {"soft_edge_blur_px": [2, 3.5]})
    assert s.soft_edge_blur_px == (2.0, 3.5) and all(isinstance(v, float)
                                                     for v in s.soft_edge_blur_px)
    with pytest.raises(SettingsError, match=r"soft_edge_blur_px must be a list \(e.g. "
                                            r"\[2.0, 3.0\]\), got 2"):
        settings_from_mapping(WallSettings, {"soft_edge_blur_px": 2})
    assert WallSettings() == settings_from_mapping(WallSettings, {})  # the defaults pass


def test_load_toml_errors_name_the_file(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[walls\nx=1")
    with pytest.raises(SettingsError, match="bad.toml: not valid TOML"):
        load_toml(bad)
    with pytest.raises(SettingsError, match="no such file"):
        load_toml(tmp_path / "missing.toml")


def test_load_toml_says_why_a_file_cannot_be_read(tmp_path, monkeypatch):
    """A file that is not UTF-8 (saved as Latin-1, or an image), a folder, or one without read
    permission is a SettingsError naming the file, not a UnicodeDecodeError or PermissionError
    traceback."""
    latin1 = tmp_path / "latin1.toml"
    latin1.write_bytes("# réglages\ncanny_low = 12.0\n".encode("latin-1"))
    with pytest.raises(SettingsError, match=r"cannot read .*latin1.toml: not UTF-8 text "
                                            r"\(is it a TOML file\?\)"):
        load_toml(latin1)
    with pytest.raises(SettingsError, match=r"cannot read .*: it is a folder"):
        load_toml(tmp_path)
    from pathlib import Path

    def refuse(self, *args, **kwargs):
        raise PermissionError(13, "Permission denied", str(self))

    monkeypatch.setattr(Path, "open", refuse)  # root reads any file: deny it here
    with pytest.raises(SettingsError, match=r"cannot read .*latin1.toml: no permission"):
        load_toml(latin1)


def test_unknown_names_suggest_the_close_spelling():
    from coast_vision.settings import did_you_mean, unknown_names

    assert did_you_mean("limit", ["model", "limits", "orientation"]) == " (did you mean 'limits'?)"
    assert did_you_mean("colour", ["model", "limits"]) == ""
    assert unknown_names(["orientatoin", "zzz"], ["orientation"]) == \
        "orientatoin (did you mean 'orientation'?), zzz"
    with pytest.raises(SettingsError, match=r"canny_hgh \(did you mean 'canny_low'\?\)"):
        settings_from_mapping(_Demo, {"canny_hgh": 1.0})
