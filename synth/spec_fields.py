"""Typed readers of spec values: every one names the spec key in its error.

The spec layer (:mod:`synth.spec`, the method modules of :mod:`synth.methods`,
:mod:`synth.pipeline`) reads TOML tables with these, and maps the library's
:class:`~synth.errors.ArgumentError` (which names a Python argument) to the spec key the
argument came from with :func:`spec_keys`.
"""

from __future__ import annotations

import difflib
import math
import os
import stat
import tomllib
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from synth.errors import ArgumentError, SpecError
from synth.linear import as_matrix, as_vector


def check_keys(table: Mapping[str, Any], allowed: set[str] | frozenset[str], where: str) -> None:
    """Refuse a key not in ``allowed``, suggesting the closest one (a typo must not pass)."""
    for key in table:
        if key not in allowed:
            close = difflib.get_close_matches(key, sorted(allowed), n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            full = f"{where}.{key}" if where else key
            raise SpecError(f"unknown key{hint}; expected one of: {', '.join(sorted(allowed))}", key=full)


def table(value: Any, key: str) -> dict:
    """A TOML table."""
    if not isinstance(value, dict):
        raise SpecError(f"expected a table, found {type(value).__name__} {value!r:.40}", key=key)
    return value


def tables(value: Any, key: str) -> list[dict]:
    """An array of tables (``[[key]]``)."""
    if not isinstance(value, list) or not all(isinstance(o, dict) for o in value):
        raise SpecError(f"expected an array of tables [[{key}]]", key=key)
    return value


def required(t: Mapping[str, Any], name: str, where: str, why: str) -> Any:
    """``t[name]``, or an error saying what the key is for."""
    if name not in t:
        raise SpecError(f"missing key: {why}", key=f"{where}.{name}" if where else name)
    return t[name]


def number(value: Any, key: str, *, positive: bool = False, nonnegative: bool = False) -> float:
    """A finite number (``positive``: > 0, ``nonnegative``: >= 0)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise SpecError(f"expected a number, found {type(value).__name__} {value!r:.40}", key=key)
    v = float(value)
    if not math.isfinite(v):
        raise SpecError(f"expected a finite number, found {value}", key=key)
    if positive and v <= 0:
        raise SpecError(f"expected a number > 0, found {value}", key=key)
    if nonnegative and v < 0:
        raise SpecError(f"expected a number >= 0, found {value}", key=key)
    return v


#: Largest spec file read (a 1000-state plant written out is about 20 MiB less).
MAX_SPEC_BYTES = 32 * 2**20


def read_spec_file(path: Path) -> bytes:
    """The bytes of a spec file: a regular file of at most :data:`MAX_SPEC_BYTES`.

    Raises
    ------
    SpecError
        Unreadable, not a regular file (a device such as ``/dev/zero``, a FIFO), or too large.
    """
    try:
        with open(path, "rb") as fh:
            if not stat.S_ISREG(os.fstat(fh.fileno()).st_mode):
                raise SpecError("expected a regular file (not a device, a FIFO or a folder)", source=str(path))
            data = fh.read(MAX_SPEC_BYTES + 1)
    except OSError as exc:
        raise SpecError(f"cannot read the spec file: {exc.strerror}", source=str(path)) from None
    if len(data) > MAX_SPEC_BYTES:
        raise SpecError(f"the spec file is larger than {MAX_SPEC_BYTES // 2**20} MiB, the limit of a spec",
                        source=str(path))
    return data


def toml(text: str, source: str) -> dict[str, Any]:
    """``tomllib.loads`` with its failures as one :class:`SpecError` naming ``source``."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SpecError(f"malformed TOML: {exc}", source=source) from None
    except RecursionError:
        raise SpecError("malformed TOML: arrays or tables nested too deeply", source=source) from None


#: Largest entry of an initial state: its costs x0' P x0 stay far from overflow (the design depends
#: only on the direction of x0; the guarantee scales with |x0|^2).
MAX_STATE = 1e100


def initial_state(value: Any, key: str, *, length: int | None = None) -> np.ndarray:
    """An initial state: a finite vector whose entries are at most :data:`MAX_STATE` in size."""
    x = vector(value, key, length=length)
    big = float(np.abs(x).max()) if x.size else 0.0
    if big > MAX_STATE:
        raise SpecError(f"expected entries of at most {MAX_STATE:g} in size, found {big:.3g}: the costs x0'Px0 "
                        "would overflow double precision (scale the states: the design depends on the direction "
                        "of x0 only, the guarantee on |x0|^2)", key=key)
    return x


def integer(value: Any, key: str, *, minimum: int | None = None, maximum: int | None = None) -> int:
    """A whole number (not a float, not a boolean), within ``[minimum, maximum]`` when given."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise SpecError(f"expected an integer, found {type(value).__name__} {value!r:.40}", key=key)
    if minimum is not None and value < minimum:
        raise SpecError(f"expected an integer >= {minimum}, found {value}", key=key)
    if maximum is not None and value > maximum:
        raise SpecError(f"expected an integer <= {maximum} (the limit of this key), found {value}", key=key)
    return value


def boolean(value: Any, key: str) -> bool:
    """``true`` or ``false``."""
    if not isinstance(value, bool):
        raise SpecError("expected true or false", key=key)
    return value


def string(value: Any, key: str, choices: tuple[str, ...] | None = None) -> str:
    """A string, one of ``choices`` when given (with a suggestion for a typo)."""
    if not isinstance(value, str):
        raise SpecError(f"expected a string, found {type(value).__name__} {value!r:.40}", key=key)
    if choices is not None and value not in choices:
        close = difflib.get_close_matches(value, choices, n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise SpecError(f"unknown value {value!r}{hint}; expected one of: {', '.join(choices)}", key=key)
    return value


def names(value: Any, key: str) -> tuple[str, ...]:
    """A list of strings."""
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise SpecError("expected a list of strings", key=key)
    return tuple(value)


def matrix(value: Any, key: str, *, shape: tuple[int | None, int | None] | None = None) -> np.ndarray:
    """A finite matrix (nested lists) of the given shape (``None``: free)."""
    with spec_keys({}, default=key):
        return as_matrix(value, key, shape=shape)


def vector(value: Any, key: str, *, length: int | None = None) -> np.ndarray:
    """A finite flat list of numbers."""
    with spec_keys({}, default=key):
        return as_vector(value, key, length=length)


def poles(value: Any, key: str) -> np.ndarray:
    """A non-empty list of poles, each a number or a pair ``[re, im]``."""
    if not isinstance(value, list) or not value:
        raise SpecError("expected a non-empty list of [re, im] pairs", key=key)
    out = []
    for i, p in enumerate(value):
        where = f"{key}[{i}]"
        if isinstance(p, (int, float)) and not isinstance(p, bool):
            out.append(complex(number(p, where), 0.0))
            continue
        if not isinstance(p, list) or len(p) != 2:
            raise SpecError(f"expected a pair [re, im], found {p!r:.40}", key=where)
        out.append(complex(number(p[0], where), number(p[1], where)))
    return np.array(out, dtype=complex)


def map_argument(argument: str | None, mapping: Mapping[str, str], default: str | None) -> str | None:
    """The spec key of a library argument: the longest prefix of ``argument`` in ``mapping``,
    with the rest of the argument appended (``outputs[1].F`` under ``{"outputs":
    "design.outputs"}`` is ``design.outputs[1].F``); ``default`` when nothing matches."""
    if argument is None:
        return default
    best = None
    for prefix in mapping:
        if (argument == prefix or argument.startswith((prefix + ".", prefix + "["))) and (
                best is None or len(prefix) > len(best)):
            best = prefix
    if best is None:
        return default if default is not None else argument
    return mapping[best] + argument[len(best):]


@contextmanager
def spec_keys(mapping: Mapping[str, str], *, default: str | None = None) -> Iterator[None]:
    """Turn an :class:`~synth.errors.ArgumentError` raised inside into a :class:`SpecError`
    naming the spec key its argument came from (:func:`map_argument`)."""
    try:
        yield
    except ArgumentError as exc:
        raise SpecError(exc.detail, key=map_argument(exc.argument, mapping, default)) from None


__all__ = ["MAX_SPEC_BYTES", "MAX_STATE", "boolean", "initial_state", "check_keys", "integer", "map_argument", "matrix",
           "names", "number", "poles", "read_spec_file", "required", "spec_keys", "string", "table", "tables", "toml",
           "vector"]
