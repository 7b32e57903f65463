"""Verification rows every method shares, and the artifact rebuilt into objects.

* :mod:`synth.checks.rows`: one row of the table (:class:`~synth.certificates.rows.Check`, from
  :mod:`synth.certificates`);
* :mod:`synth.checks.rebuild`: an artifact turned back into models, plant and controller;
* :mod:`synth.checks.simulation`: the discretization re-derived, stability, the closed loop
  re-simulated on the linear and the nonlinear plant;
* :mod:`synth.checks.switched`: the checks of a switched H2 design (its certificate re-checks
  itself, :mod:`synth.certificates.lyapunov_metzler`).

The methods (:mod:`synth.methods`) compose them; :func:`synth.verify.verify_artifact`
dispatches to the method of an artifact.
"""
