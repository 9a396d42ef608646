"""Stage settings from mappings (a pipeline recipe's TOML table, ``--set`` options).

Each stage has a frozen dataclass of settings with defaults. :func:`settings_from_mapping` builds
one from a mapping key for key; an unknown key is an error that lists the valid ones, so a typo in
a recipe never silently falls back to a default.
"""

from __future__ import annotations

import dataclasses
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any, TypeVar

from .errors import SettingsError

T = TypeVar("T")


def settings_from_mapping(cls: type[T], mapping: Mapping[str, Any] | None, *, where: str = "") -> T:
    """Build a settings dataclass ``cls`` from ``mapping``.

    Parameters
    ----------
    cls : dataclass type
        The stage's settings class.
    mapping : mapping or None
        Keys are field names. ``None`` gives the defaults.
    where : str, optional
        Where the mapping came from (e.g. ``"aorta_to_plan.toml [walls]"``), for messages.

    Returns
    -------
    settings : cls

    Raises
    ------
    SettingsError
        An unknown key, or a value of the wrong type.
    """
    mapping = dict(mapping or {})
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(mapping) - set(fields))
    if unknown:
        loc = f" in {where}" if where else ""
        raise SettingsError(
            f"unknown {cls.__name__} key(s){loc}: {', '.join(unknown)}; "
            f"valid keys are: {', '.join(sorted(fields))}"
        )
    coerced = {}
    for key, value in mapping.items():
        default = getattr(cls(), key) if _has_defaults(cls) else None
        if isinstance(default, tuple) and isinstance(value, list):
            value = tuple(value)
        if isinstance(default, float) and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if default is not None and not isinstance(value, type(default)):
            raise SettingsError(
                f"{cls.__name__}.{key} must be {type(default).__name__}, got {value!r}"
            )
        coerced[key] = value
    try:
        return cls(**coerced)
    except (TypeError, ValueError) as exc:
        raise SettingsError(f"bad {cls.__name__}: {exc}") from exc


def _has_defaults(cls: type) -> bool:
    return all(
        f.default is not dataclasses.MISSING or f.default_factory is not dataclasses.MISSING
        for f in dataclasses.fields(cls)
    )


def load_toml(path: str | Path) -> dict[str, Any]:
    """Read a TOML file, turning a syntax error into a :class:`SettingsError` naming the file."""
    p = Path(path)
    try:
        with p.open("rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError as exc:
        raise SettingsError(f"{p}: no such file") from exc
    except tomllib.TOMLDecodeError as exc:
        raise SettingsError(f"{p}: not valid TOML ({exc})") from exc
