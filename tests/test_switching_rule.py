"""The switching rule that does not chatter (issue 18 section 2): hysteresis on the argmin under the
guarantee's budget (synth.controllers.state_feedback.BudgetedSwitchedFeedback, docs/theory.md).

Its guarantee is the argmin rule's, min_i x0' P_i x0, for every hysteresis: checked on the shipped
IP02 design and on seeded random three-mode plants from random starts, with the budget invariant
(b_k >= min_i x_k' P_i x_k) at every sample."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import PLANTS_DIR

from synth.cli import main
from synth.controllers.state_feedback import BudgetedSwitchedFeedback
from synth.linear import LinearModel
from synth.parallel import Execution
from synth.synthesis.lm_h2 import lm_h2

IP02 = (PLANTS_DIR / "ip02-networked-h2.toml").read_text()


def _run(ctrl, A, B, x0, steps=400):
    """The discrete loop x+ = A x + B u under a controller with memory: cost, switches, budget slack."""
    x = np.asarray(x0, float)
    ctrl.reset(x)
    cost, modes, slack = 0.0, [], []
    for _ in range(steps):
        b = ctrl.budget
        i = ctrl.choose(x)
        E, F = ctrl.outputs[i]
        u = ctrl.step(x)
        z = E @ x + F @ u
        cost += float(z @ z)
        modes.append(ctrl.last_mode)
        x = A @ x + B @ u
        slack.append(b - float(np.min(ctrl.values(x))) - float(z @ z))  # b_{k+1} - min V(x_{k+1}) >= 0
    return cost, int(np.count_nonzero(np.diff(modes))), min(slack)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_random_three_mode_designs_keep_their_guarantee(seed):
    rng = np.random.default_rng([18, seed])
    A = rng.standard_normal((3, 3))
    A *= 1.3 / max(abs(np.linalg.eigvals(A)))
    B = rng.standard_normal((3, 1))
    outs = [(np.vstack([rng.standard_normal((1, 3)), np.zeros((1, 3))]), np.array([[0.0], [rng.uniform(0.2, 1)]]))
            for _ in range(3)]
    d = lm_h2(LinearModel(A, B, period=0.1), outs, np.ones(3), period=None, execution=Execution(jobs=1))
    assert d.status == "optimal"
    starts = rng.standard_normal((8, 3))
    for eta in (0.0, 0.3, 3.0):
        ctrl = BudgetedSwitchedFeedback(d.controller.gains, d.controller.lyapunov, outs, hysteresis=eta)
        for x0 in starts:
            guarantee = float(np.min(d.controller.values(x0)))
            cost, _, slack = _run(ctrl, A, B, x0, steps=200)
            assert cost <= guarantee * (1 + 1e-9) and slack >= -1e-9 * guarantee, (eta, x0)


def test_ip02_switches_far_less_and_verify_passes(tmp_path, capsys):
    """Seed 002 section 3.3's design with the rule (hysteresis 1): far fewer switches above the floor
    than the argmin rule, the cost under the same guarantee, and every verify row passes."""
    spec, out = tmp_path / "h.toml", tmp_path / "h.json"
    spec.write_text(IP02.replace('method = "lm-h2"', 'method = "lm-h2"\nswitching = "hysteresis"\nhysteresis = 1.0'))
    assert main(["solve", str(spec), "--out", str(out), "-q"]) == 0
    art = json.loads(out.read_text())
    assert art["controller"]["rule"]["kind"] == "hysteresis" and art["controller"]["switching"] == "argmin_i x' P_i x"
    assert main(["verify", str(out), "--json", str(tmp_path / "v.json")]) == 0
    rows = {r["name"]: r for r in json.loads((tmp_path / "v.json").read_text())}
    row = next(r for n, r in rows.items() if n.startswith("switching rule with memory"))
    assert row["data"]["switches_above_floor"] * 5 <= row["data"]["argmin_switches_above_floor"]
    cost = rows["linear plant: simulated cost <= guarantee"]["data"]
    assert cost["simulated_cost"] <= cost["guaranteed"]


@pytest.mark.parametrize("text, key", [
    (IP02.replace("[sampling]\nperiod = 0.1\n", "")
     .replace('method = "lm-h2"', 'method = "lm-h2"\nswitching = "hysteresis"'), "design.switching"),
    (IP02.replace('method = "lm-h2"', 'method = "lm-h2"\nhysteresis = 0.5'), "design.hysteresis"),
    (IP02.replace('method = "lm-h2"', 'method = "lm-h2"\nswitching = "hysteresis"\nhysteresis = -1.0'),
     "design.hysteresis"),
])
def test_bad_rule_settings_are_one_line(tmp_path, capsys, text, key):
    spec = tmp_path / "s.toml"
    spec.write_text(text)
    assert main(["solve", str(spec), "--out", str(tmp_path / "a.json")]) == 2
    err = capsys.readouterr().err
    assert key in err and err.count("\n") == 1
