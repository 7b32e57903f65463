"""Files as synth writes them, and JSON as it reads it.

Every file synth writes (artifacts, identification results, check tables, CSV, plots) goes through
:func:`write_bytes`: a regular file is written atomically (a temporary file in the target folder,
then a rename, keeping a replaced file's permission bits but never its setuid, setgid or sticky
bit); a symbolic link is followed (the file it names is replaced, the link stays); a target that
is not a regular file (``/dev/null``, a FIFO, a terminal) is written through, never renamed over.
JSON is read without NaN or infinities."""

from __future__ import annotations

import errno
import json
import math
import os
import stat
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from synth.errors import ArgumentError


def jsonable(value: Any) -> Any:
    """Convert numpy values to JSON types; complex numbers become ``[re, im]``; NaN and
    infinities become ``None``."""
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        if np.iscomplexobj(value):
            return [[float(np.real(z)), float(np.imag(z))] for z in value.ravel()]
        return jsonable(value.tolist())
    if isinstance(value, (np.floating, float)):
        v = float(value)
        return v if math.isfinite(v) else None
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, complex):
        return [value.real, value.imag]
    return value


def check_target(path: str | Path, *, inputs: tuple[str | Path, ...] = ()) -> Path:
    """Check, before any work, that ``path`` can receive a file.

    Raises
    ------
    ArgumentError
        (argument ``path``) if the name is empty, is a folder, lies in a folder that does not
        exist or cannot be written, or is one of ``inputs`` (the file would replace its own
        input).
    """
    if not str(path).strip():
        raise ArgumentError("expected a file name, found an empty one", argument="path")
    if str(path).endswith(("/", os.sep)):
        raise ArgumentError(f"{str(path)!r} ends with a path separator, expected a file name", argument="path")
    path = Path(path)
    if path.is_dir():
        raise ArgumentError(f"{str(path)!r} is a folder, expected a file name", argument="path")
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise ArgumentError(f"cannot write {path.name}: folder {str(folder)!r} does not exist", argument="path")
    for other in inputs:
        if Path(other).exists() and path.exists() and os.path.samefile(path, other):
            raise ArgumentError(f"{str(path)!r} is the input file {str(other)!r}: writing there would destroy it",
                                argument="path")
    if not os.access(folder, os.W_OK | os.X_OK) or (path.exists() and not os.access(path, os.W_OK)):
        raise ArgumentError(f"cannot write {path.name} in {str(folder)!r}: permission denied", argument="path")
    return path


def _new_file_mode() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def _describe(exc: OSError) -> str:
    """``No space left on device (ENOSPC)``."""
    name = errno.errorcode.get(exc.errno or 0)
    text = exc.strerror or str(exc)
    return f"{text} ({name})" if name else text


def write_bytes(data: bytes, path: str | Path) -> Path:
    """Write ``data`` to ``path`` (module docstring: atomic for a regular file, through for others).

    Raises
    ------
    ArgumentError
        If the target cannot be written (:func:`check_target`), or the write fails (a full
        disk or device: argument ``path``, the error named, a previous regular file intact).
    """
    path = check_target(path)
    if path.is_symlink():
        path = Path(os.path.realpath(path))
    if path.exists() and not stat.S_ISREG(os.stat(path).st_mode):
        try:
            with open(path, "wb") as fh:
                fh.write(data)
        except OSError as exc:
            raise ArgumentError(f"cannot write {path.name}: {_describe(exc)}", argument="path") from None
        return path
    folder = path.parent if str(path.parent) else Path(".")
    mode = (os.stat(path).st_mode & 0o777) if path.exists() else _new_file_mode()
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=folder)
    except OSError as exc:
        raise ArgumentError(f"cannot write in {str(folder)!r}: {_describe(exc)}", argument="path") from None
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    except BaseException as exc:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        if isinstance(exc, OSError):
            raise ArgumentError(f"cannot write {path.name}: {_describe(exc)} (nothing was replaced)",
                                argument="path") from None
        raise
    return path


def write_text(text: str, path: str | Path) -> Path:
    """:func:`write_bytes` of ``text`` in UTF-8."""
    return write_bytes(text.encode("utf-8"), path)


def write_json(obj: Any, path: str | Path) -> Path:
    """Write ``obj`` as JSON to ``path`` (:func:`write_bytes`: a reader never sees a half-written file).

    Raises
    ------
    ArgumentError
        If the target cannot be written (:func:`check_target`), or the write fails.
    ValueError
        If ``obj`` holds NaN or infinity (JSON forbids them).
    """
    check_target(path)
    return write_text(json.dumps(obj, indent=1, allow_nan=False) + "\n", path)


def read_json(path: str | Path) -> Any:
    """Parse a JSON file, refusing NaN and infinities.

    Raises
    ------
    OSError, UnicodeDecodeError
        If the file cannot be read as UTF-8 text.
    ValueError
        If it is not JSON, holds NaN or infinity, or nests more deeply than Python can parse.
    """
    text = Path(path).read_text(encoding="utf-8")
    try:
        return json.loads(text, parse_constant=_reject_constant)
    except RecursionError:
        raise ValueError("not valid JSON for synth: nested too deeply") from None


def _reject_constant(name: str):
    raise ValueError(f"{name} is not allowed (JSON has no NaN or infinity; use null)")

