"""The rows of a verification table: :class:`synth.certificates.rows.Check` and
:func:`~synth.certificates.rows.stored_matches`, kept importable here (the checks and the docs'
examples import them from this module)."""

from __future__ import annotations

from synth.certificates.rows import Check, stored_matches

__all__ = ["Check", "stored_matches"]
