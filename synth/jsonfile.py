"""JSON files as synth writes and reads them: atomically written (a temporary file in the target
folder, then a rename, keeping a replaced file's permissions), read without NaN or infinities."""

from __future__ import annotations

import json
import math
import os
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


def write_json(obj: Any, path: str | Path) -> Path:
    """Write ``obj`` as JSON to ``path`` atomically (temporary file, then rename).

    Used for every JSON file synth writes (artifacts, identification results,
    check tables): a reader never sees a half-written file.

    Raises
    ------
    ArgumentError
        If the target folder does not exist or is not writable (argument ``path``).
    ValueError
        If ``obj`` holds NaN or infinity (JSON forbids them).
    """
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise ArgumentError(f"cannot write {path.name}: folder {str(folder)!r} does not exist", argument="path")
    text = json.dumps(obj, indent=1, allow_nan=False)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=folder)
    except OSError as exc:
        raise ArgumentError(f"cannot write in {str(folder)!r}: {exc.strerror}", argument="path") from None
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.write("\n")
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
    return path

