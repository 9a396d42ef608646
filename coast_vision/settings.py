"""Stage settings from mappings (a pipeline recipe's TOML table, ``--set`` options).

Each stage has a frozen dataclass of settings with defaults. :func:`settings_from_mapping` builds
one from a mapping key for key; an unknown key is an error that lists the valid ones, so a typo in
a recipe never silently falls back to a default.
"""

from __future__ import annotations

import dataclasses
import difflib
import tomllib
from collections.abc import Iterable, Mapping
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
            f"unknown {cls.__name__} key(s){loc}: {unknown_names(unknown, fields)}; "
            f"valid keys are: {', '.join(sorted(fields))}"
        )
    loc = f" (in {where})" if where else ""
    defaults = cls() if _has_defaults(cls) else None
    coerced = {}
    for key, value in mapping.items():
        default = getattr(defaults, key) if defaults is not None else None
        if isinstance(default, tuple) and isinstance(value, list):
            value = tuple(float(v) if _is_int(v) and all(isinstance(d, float) for d in default)
                          else v for v in value)
        if isinstance(default, float) and _is_int(value):
            value = float(value)
        if default is not None and not isinstance(value, type(default)):
            raise SettingsError(
                f"{cls.__name__}.{key} must be {_kind(default)}, got {value!r}{loc}"
            )
        if isinstance(default, tuple) and default and \
                not all(isinstance(v, type(default[0])) for v in value):
            raise SettingsError(
                f"{cls.__name__}.{key} must be {_kind(default)}, got {list(value)!r}{loc}"
            )
        coerced[key] = value
    try:
        return cls(**coerced)
    except SettingsError as exc:  # a value out of its range: say where it came from
        raise SettingsError(f"{exc}{loc}") from None
    except (TypeError, ValueError) as exc:
        raise SettingsError(f"bad {cls.__name__}: {exc}{loc}") from exc


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _kind(default: Any) -> str:
    """How a value like ``default`` is written in TOML, for messages."""
    if isinstance(default, bool):
        return "true or false"
    if isinstance(default, int):
        return "a whole number"
    if isinstance(default, float):
        return "a number"
    if isinstance(default, str):
        return "a string"
    if isinstance(default, tuple):
        ex = ", ".join(f"{v!r}" for v in default[:2]) if default else "2.0, 3.0"
        return f"a list (e.g. [{ex}])"
    return type(default).__name__


def _has_defaults(cls: type) -> bool:
    return all(
        f.default is not dataclasses.MISSING or f.default_factory is not dataclasses.MISSING
        for f in dataclasses.fields(cls)
    )


def did_you_mean(name: str, known: Iterable[str]) -> str:
    """`` (did you mean 'limits'?)`` when ``name`` is close to one of ``known``, else ``""``."""
    close = difflib.get_close_matches(name, list(known), n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


def unknown_names(unknown: Iterable[str], known: Iterable[str]) -> str:
    """The ``unknown`` names, comma-separated, each with the known name it is close to.

    Parameters
    ----------
    unknown : iterable of str
        Names a file or mapping has that nothing reads.
    known : iterable of str
        The names that are read.

    Returns
    -------
    str
        E.g. ``"limit (did you mean 'limits'?), colour"``.
    """
    known = list(known)
    return ", ".join(f"{u}{did_you_mean(u, known)}" for u in unknown)


def load_toml(path: str | Path) -> dict[str, Any]:
    """Read a TOML file.

    Parameters
    ----------
    path : path-like

    Returns
    -------
    dict

    Raises
    ------
    SettingsError
        No such file, a folder, no permission to read it, not UTF-8 text (an image, a file
        saved in another encoding), or a syntax error; the message names the file.
    """
    p = Path(path)
    try:
        with p.open("rb") as fh:
            data = fh.read()
        if data.startswith(b"\xef\xbb\xbf"):  # (tomllib: "Invalid statement at line 1")
            raise SettingsError(f"{p}: the file begins with a UTF-8 byte-order mark, which TOML "
                                "does not allow; save it as UTF-8 without a BOM")
        return loads_toml(data.decode("utf-8"), where=str(p))
    except FileNotFoundError as exc:
        raise SettingsError(f"{p}: no such file") from exc
    except IsADirectoryError:
        raise SettingsError(f"cannot read {p}: it is a folder; give a TOML file") from None
    except PermissionError:
        raise SettingsError(f"cannot read {p}: no permission (see ls -l {p})") from None
    except UnicodeDecodeError:
        raise SettingsError(f"cannot read {p}: not UTF-8 text (is it a TOML file?); save it "
                            "as UTF-8") from None
    except OSError as exc:
        raise SettingsError(f"cannot read {p}: {exc.strerror or exc}") from None


def loads_toml(text: str, *, where: str) -> dict[str, Any]:
    """Parse TOML ``text`` (read from ``where``, which the error names).

    Raises
    ------
    SettingsError
        A syntax error.
    """
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SettingsError(f"{where}: not valid TOML ({exc})") from exc
