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


def test_wrong_type_is_named():
    with pytest.raises(SettingsError, match="min_chain_px must be int"):
        settings_from_mapping(_Demo, {"min_chain_px": "forty"})


def test_load_toml_errors_name_the_file(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[walls\nx=1")
    with pytest.raises(SettingsError, match="bad.toml: not valid TOML"):
        load_toml(bad)
    with pytest.raises(SettingsError, match="no such file"):
        load_toml(tmp_path / "missing.toml")
