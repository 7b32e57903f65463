"""The artifact's JSON Schema generated from the types that write the artifact: the registered
controller types (:data:`synth.controllers.codec.CODECS`, their ``JSON_SCHEMA``) and methods
(:data:`synth.methods.METHODS`, their ``artifact_schema``), added to the common part by
:func:`synth.schema.assemble`.

``synth/schema/artifact.schema.json``, which ``synth verify`` validates against and other tools
read, is this module's output: ``python -m synth.methods.schema`` rewrites it, and
``tests/test_schema_generated.py`` fails when it is not current.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from synth.controllers.codec import CODECS
from synth.methods.registry import METHODS
from synth.schema import SCHEMA_FILE, assemble, dumps

#: The shipped schema file.
SHIPPED = Path(__file__).resolve().parent.parent / SCHEMA_FILE


def _builtin(cls: type) -> bool:
    return cls.__module__.startswith("synth.")


def generate(*, builtin: bool = True) -> dict[str, Any]:
    """The artifact schema of the registered controller types and methods, in the order registered;
    ``builtin``: only synth's own (the shipped file), not those registered by a user's code."""
    controllers = [cls for cls in CODECS.values() if not builtin or _builtin(cls)]
    methods = [m for m in METHODS.values() if not builtin or _builtin(type(m))]
    return assemble(controllers, methods)


def write(path: str | Path = SHIPPED) -> Path:
    """Write :func:`generate`'s schema (synth's own types) to ``path``, by default the shipped file."""
    path = Path(path)
    path.write_text(dumps(generate()), encoding="utf-8")
    return path


__all__ = ["SHIPPED", "generate", "write"]

if __name__ == "__main__":
    print(write())
