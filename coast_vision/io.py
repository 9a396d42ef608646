"""Atomic file writing: nothing this package writes is ever left half-written.

Every writer goes through :func:`atomic_write` (or the helpers built on it): the content goes to a
temporary file in the destination folder, is flushed and fsynced, and is then renamed over the
destination with :func:`os.replace`, which is atomic on POSIX and Windows. A command that writes
several files that belong together (a plan's CSV, sidecar and figure) uses :func:`write_outputs`:
all of them or none; :func:`check_output_paths` refuses, before any work, places that cannot be
written.
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
import zlib
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import IO, Any

from .errors import OutputWriteError


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike, mode: str = "w", *, fsync: bool = True,
                 **open_kwargs: Any) -> Iterator[IO]:
    """Open a temporary file beside ``path``; rename it onto ``path`` only on success.

    Parameters
    ----------
    path : path-like
        Destination. Its parent folder is created if missing.
    mode : {"w", "wb"}
        Text or binary.
    fsync : bool
        Flush the file to disk before the rename (default). False keeps the rename's
        all-or-nothing but not the durability across a power cut (fine for files that are cheap
        to make again, such as batch overlays, and much faster when there are hundreds).
    **open_kwargs
        Passed to :func:`open` (e.g. ``newline=""`` for CSV).

    Yields
    ------
    file object
        Write to it; on an exception the temporary file is removed and ``path`` is untouched.
    """
    if mode not in ("w", "wb"):
        raise ValueError(f"atomic_write mode must be 'w' or 'wb', not {mode!r}")
    dest = Path(path)
    try:
        dest.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{dest.name}.", suffix=".tmp", dir=dest.parent)
    except OSError as exc:  # said of the folder, not of the temporary file's name
        blocker = next((a for a in (dest.parent, *dest.parent.parents)
                        if a.exists() and not a.is_dir()), None)
        raise OSError(f"{blocker} is a file, not a folder" if blocker is not None
                      else f"{exc.strerror} (the folder {dest.parent})") from None
    try:
        # mkstemp creates the file 0600; give the result the permissions open() would
        os.chmod(tmp, 0o666 & ~_umask())
        with os.fdopen(fd, mode, **open_kwargs) as fh:
            yield fh
            fh.flush()
            if fsync:
                os.fsync(fh.fileno())
        os.replace(tmp, dest)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def write_text_atomic(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` to ``path`` atomically (UTF-8)."""
    with atomic_write(path, "w", encoding="utf-8") as fh:
        fh.write(text)


def json_text(obj: Any) -> str:
    """``obj`` as the project's JSON files hold it: indented, keys in their order, a final
    newline."""
    return json.dumps(obj, indent=2, sort_keys=False) + "\n"


def write_json_atomic(path: str | os.PathLike, obj: Any) -> None:
    """Write ``obj`` as indented JSON (:func:`json_text`) to ``path`` atomically."""
    write_text_atomic(path, json_text(obj))


#: What the PNG files this package writes say in their ``Software`` text chunk
#: (:func:`png_tagged`, :func:`figure_metadata`), for whoever looks at a file later.
#: (``coast run`` takes any PNG under its output names for a run's, tagged or not: an older
#: version's were not; see ``pipeline._not_a_runs``.)
PNG_SOFTWARE = "coast-vision"
_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_PNG_TAG = b"Software\x00" + PNG_SOFTWARE.encode("latin-1")


def png_tagged(data: bytes) -> bytes:
    """PNG bytes with a ``tEXt`` chunk ``Software`` = :data:`PNG_SOFTWARE` after the header
    chunk (OpenCV's encoder writes none); other bytes unchanged."""
    if not data.startswith(_PNG_SIGNATURE) or data[12:16] != b"IHDR":
        return data
    end = 33  # signature 8, IHDR: length 4, type 4, data 13, CRC 4
    chunk = (len(_PNG_TAG).to_bytes(4, "big") + b"tEXt" + _PNG_TAG
             + zlib.crc32(b"tEXt" + _PNG_TAG).to_bytes(4, "big"))
    return data[:end] + chunk + data[end:]


def is_tagged_png(path: str | os.PathLike) -> bool:
    """Whether the file is a PNG that this package wrote (its ``Software`` chunk, which comes
    before the pixel data, in its first 4 KB)."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(4096)
    except OSError:
        return False
    return head.startswith(_PNG_SIGNATURE) and b"tEXt" + _PNG_TAG in head


def figure_metadata(fmt: str) -> dict[str, Any]:
    """``savefig``'s ``metadata`` for ``fmt``: the Software entry for a PNG (matplotlib's
    own otherwise), nothing for the other formats."""
    return {"metadata": {"Software": PNG_SOFTWARE}} if fmt.lower() == "png" else {}


def save_figure_atomic(fig: Any, path: str | os.PathLike, **savefig_kwargs: Any) -> None:
    """Save a matplotlib figure atomically; the format follows ``path``'s suffix (a PNG says
    :data:`PNG_SOFTWARE` wrote it)."""
    fmt = Path(path).suffix.lstrip(".") or "png"
    with atomic_write(path, "wb") as fh:
        fig.savefig(fh, format=fmt, **{**figure_metadata(fmt), **savefig_kwargs})


def write_image_atomic(path: str | os.PathLike, image: Any, *, params: Any = None,
                       fsync: bool = True) -> None:
    """Encode ``image`` (a numpy array, BGR or gray) with OpenCV and write it atomically.

    ``params`` are OpenCV's encoder flags (e.g. ``[cv2.IMWRITE_PNG_COMPRESSION, 1]``);
    ``fsync`` as for :func:`atomic_write`. A PNG says :data:`PNG_SOFTWARE` wrote it.
    """
    import cv2

    ext = Path(path).suffix or ".png"
    try:
        ok, buf = cv2.imencode(ext, image, list(params) if params else [])
    except cv2.error:  # no encoder for the suffix
        raise ValueError(f"OpenCV cannot write {ext!r} files; give a .png (or .jpg, .tif, "
                         ".webp) name") from None
    if not ok:
        raise ValueError(f"OpenCV could not encode an image as {ext!r}")
    with atomic_write(path, "wb", fsync=fsync) as fh:
        fh.write(png_tagged(buf.tobytes()) if ext.lower() == ".png" else buf.tobytes())


def check_output_paths(paths: Sequence[str | os.PathLike]) -> None:
    """Refuse, before any work, output files that cannot be written.

    Parameters
    ----------
    paths : sequence of path-like
        The files a command is going to write.

    Raises
    ------
    OutputWriteError
        A path is an existing folder, the nearest existing folder above it is a file, or that
        folder is not writable, or two of the paths are one file (one output would overwrite
        the other: ``coast model fit --out r/fit.json --report r`` kept the report's fit.json
        and said it wrote the parameters); the message says which and what to do.
    """
    seen: dict[str, Path] = {}
    for p in map(Path, paths):
        key = os.path.normcase(os.path.realpath(p))
        if key in seen:
            raise OutputWriteError(
                f"cannot write {p}: two of this command's outputs are that file"
                + (f" ({seen[key]} and {p})" if str(seen[key]) != str(p) else "")
                + "; give them different names (or another folder)")
        seen[key] = p
    for p in map(Path, paths):
        if p.is_dir():
            raise OutputWriteError(f"cannot write {p}: a folder of that name is in the way; "
                                   "give another name or move the folder")
        q = p.parent
        while not q.exists() and q != q.parent:
            q = q.parent
        if q.exists() and not q.is_dir():
            raise OutputWriteError(f"cannot write {p}: {q} is a file, not a folder; give "
                                   "another name")
        if q.is_dir() and not os.access(q, os.W_OK | os.X_OK):
            raise OutputWriteError(f"cannot write {p}: no permission to write in {q}")


def render_to_bytes(draw: Callable[[Path], object]) -> dict[str, bytes]:
    """The files a writer that can only write to paths makes, as bytes, for
    :func:`write_outputs`: ``draw(folder)`` writes them into a temporary folder, which is then
    removed. Returns ``{path relative to the folder (/-separated): bytes}``."""
    with tempfile.TemporaryDirectory(prefix="coast-render-") as tmp:
        draw(Path(tmp))
        return {p.relative_to(tmp).as_posix(): p.read_bytes()
                for p in sorted(Path(tmp).rglob("*")) if p.is_file()}


def write_outputs(files: Sequence[tuple[str | os.PathLike, bytes]]) -> None:
    """Write a set of files all or none: each to a temporary file beside it first (flushed and
    fsynced), then all renamed onto their names; on any failure the temporary files and the
    files this call already renamed are removed.

    Parameters
    ----------
    files : sequence of (path-like, bytes)
        Destination and content; a missing parent folder is created.

    Raises
    ------
    OutputWriteError
        Naming the file that could not be written and why (none of the set is left, nor a
        folder this call made for them).
    """
    staged: list[tuple[str, Path]] = []
    done: list[Path] = []
    made: list[Path] = []  # the folders this call made, outermost first
    dest = None
    try:
        mode = 0o666 & ~_umask()
        for d, data in files:
            dest = Path(d)
            if dest.is_dir():
                raise IsADirectoryError(21, "a folder of that name is in the way", str(dest))
            made += reversed([q for q in (dest.parent, *dest.parent.parents)
                              if not q.exists()])
            dest.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(prefix=f".{dest.name}.", suffix=".tmp", dir=dest.parent)
            staged.append((tmp, dest))
            os.chmod(tmp, mode)
            with os.fdopen(fd, "wb") as fh:
                fh.write(data)
                fh.flush()
                os.fsync(fh.fileno())
        for tmp, d in staged:
            dest = d
            os.replace(tmp, d)
            done.append(d)
    except OSError as exc:
        for tmp, _ in staged:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
        for d in done:
            with contextlib.suppress(OSError):
                d.unlink()
        for q in reversed(made):  # innermost first; only when left empty
            with contextlib.suppress(OSError):
                q.rmdir()
        why = exc.strerror or str(exc)
        if exc.filename is not None and Path(exc.filename) != dest:
            why += f" ({exc.filename})"
        names = ", ".join(Path(d).name for d, _ in files)
        raise OutputWriteError(f"cannot write {dest}: {why}; none of {names} was written") \
            from None
