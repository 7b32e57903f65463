"""Certificates that write and re-check themselves, in numpy and scipy only.

A design's certificate is a frozen dataclass: :meth:`to_json` writes the artifact's ``certificates``
entry, ``from_json(entry, **context)`` reads it back (with what the entry does not hold: the
controller's matrices, the time base), and ``recheck(model, ...)`` returns the verification rows
(:class:`~synth.certificates.rows.Check`) of the certificate against a model and the costs it
certifies.  Synthesis builds them, ``synth verify`` rebuilds and re-checks them; this package
imports neither :mod:`synth.synthesis` nor cvxpy.

* :mod:`synth.certificates.rows`: one row of a verification table;
* :mod:`synth.certificates.riccati`: the Riccati equations of an LQR design and
  :class:`~synth.certificates.riccati.RiccatiCertificate`;
* :mod:`synth.certificates.lyapunov_metzler`: each mode's plant and closed loop, the margin, the
  rows of the a-posteriori check, and
  :class:`~synth.certificates.lyapunov_metzler.LyapunovMetzlerCertificate`;
* :mod:`synth.certificates.network`: a network's coordinator,
  :class:`~synth.certificates.network.NetworkCertificate` (that certificate on the augmented
  modes and the record of the lift of its ``P_i``, :class:`~synth.certificates.network.Lift`).
"""

from __future__ import annotations

from synth.certificates.lyapunov_metzler import LyapunovMetzlerCertificate
from synth.certificates.network import Lift, NetworkCertificate
from synth.certificates.riccati import RiccatiCertificate
from synth.certificates.rows import Check

__all__ = ["Check", "Lift", "LyapunovMetzlerCertificate", "NetworkCertificate", "RiccatiCertificate"]
