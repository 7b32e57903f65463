"""Analyses of a designed closed loop, by simulation and by certificate.

* :mod:`synth.analysis.furuta_roa`: regions of attraction of the Furuta pendulum's loops
  (simulation sweeps in parallel, sublevel-set certificates).
* :mod:`synth.analysis.reaction_wheel`: seed 003's pulse and offset experiments.
* :mod:`synth.analysis.switched`: a switched design against each of its modes alone.
"""
