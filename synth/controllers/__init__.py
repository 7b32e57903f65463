"""Controllers as the simulator runs them: state feedback, switched state feedback, and the
nonlinear and classical laws of the seeds.

* :mod:`synth.controllers.state_feedback`: ``u = -K x`` and ``u = -K_sigma x`` with
  ``sigma(x) = argmin_i x' P_i x``.
* :mod:`synth.controllers.reaction_wheel_pid`: discrete PID with filtered derivative and
  anti-windup for the reaction-wheel pendulum (seed 003, eqs. (30)-(36)).
* :mod:`synth.controllers.furuta`: partial feedback linearization and SIDA-PBC for the
  Furuta pendulum (seed 000, chapters 4-5).
* :mod:`synth.controllers.network`: the coordinator of several plants on one channel
  (``argmin_i xi' P_i xi`` picks the member served, the others hold their inputs).

Each is a controller object the simulator understands (see :mod:`synth.simulate`):
a static map ``u = c(dx)``, a sampled controller with ``reset(dx0)`` and ``step(dy)``, or a
continuous dynamic controller with ``n_states``, ``initial_state(dx0)``, ``output(xc, dy, t)``
and ``derivative(xc, dy, t)``.
"""
