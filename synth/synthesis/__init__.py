"""Synthesis methods: one entry point each, continuous or discrete decided by the model.

* :func:`synth.synthesis.lqr.lqr`: linear-quadratic regulator (with cross term).
* :func:`synth.synthesis.place.place`: pole placement.
* :func:`synth.synthesis.lm_h2.lm_h2`: Lyapunov-Metzler switched H2 state feedback.
* :func:`synth.synthesis.network_h2.network_h2`: the same as the coordinator of several plants
  on one channel, with its reference schedules (:mod:`synth.synthesis.schedules`).

Each returns a :class:`synth.synthesis.result.Design`.
"""
