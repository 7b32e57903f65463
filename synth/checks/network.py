"""Verification of a network artifact: several plants on one channel, the switching rule as the
coordinator (``lm-h2`` on ``[plant] model = "network"``, :mod:`synth.synthesis.network_h2`).

Everything is rebuilt from the artifact alone: each member's plant from ``plant.members``
(a built-in model from its parameters and linearization, a linear one from its ``A``, ``B``),
its cost output and initial state from ``network.members``; from them the augmented model of
:func:`synth.network.network_model` is derived again and compared with the stored
``discretization.modes``.  The rows then re-check the Lyapunov-Metzler inequalities of the
stored (lifted) ``P_i``, ``K_i``, ``Pi`` with the margin re-derived from the round robin,
re-derive the references (dedicated channels, round robin, best periodic, relaxed DP) and the
grid or search costs, and simulate the members' own plants (nonlinear where built in, with the
spec's saturation) under the coordinator with held inputs: each member's continuous plant
between samples, the member served at each sample counted.

:func:`rebuild_network` is this module's counterpart of :func:`synth.checks.rebuild.rebuild`
(whose gains are ``m x n`` of one plant; here they are ``q x n_xi``): the network method's
rebuild (:mod:`synth.methods.network`), found by the artifact's ``method_tag``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any

import numpy as np
import scipy.linalg

from synth import tolerances
from synth.certificates.network import NetworkCertificate
from synth.certificates.riccati import single_mode_solution
from synth.checks.rebuild import Rebuilt
from synth.checks.rows import Check
from synth.checks.switched import evaluation_rows
from synth.controllers import codec
from synth.controllers.network import NetworkCoordinator
from synth.errors import ArgumentError, ArtifactError
from synth.linear import LinearModel, TimeBase, as_matrix
from synth.network import Member, NetworkModel, network_model
from synth.plants import PLANTS, build_plant
from synth.problems.lmi_check import check_lm_h2_lmi
from synth.sampling import QuadraticCost, discretize
from synth.simulate import CONVERGED, SETTLED, Trajectory, simulate
from synth.synthesis import network_h2 as nh
from synth.synthesis import schedules as sc

#: Seconds of computation a verification simulation may take.
SIMULATION_BUDGET = 60.0
#: Largest design.periodic_budget verify re-derives (schedules solved; a larger stored budget fails its row).
VERIFY_MAX_BUDGET = 20000
#: Simulated horizon: the round robin's closed loop decays by ``e^-HORIZON_DECAY`` (in |xi|).
HORIZON_DECAY = 20.0


@dataclass(frozen=True, eq=False)
class NetworkRebuilt(Rebuilt):
    """A network artifact turned back into objects.

    ``model`` is the stored ``model`` (the members side by side), ``design_model`` its exact
    discretization, ``controller`` the coordinator (gains ``q x n_xi``), ``x0`` the members'
    absolute initial states side by side, ``x_eq``/``u_eq`` their operating points side by side.

    Attributes
    ----------
    members : tuple of synth.network.Member
        Each with its plant (built-in: rebuilt from its parameters), operating point and absolute ``x0``.
    network : NetworkModel
        Re-derived from the members (not read from ``discretization.modes``).
    xi0 : ndarray
        ``[x0 - x_eq; 0]``: the augmented initial state of the guarantee.
    """

    members: tuple[Member, ...]
    network: NetworkModel
    xi0: np.ndarray


def _get(d: Any, key: str, where: str):
    if not isinstance(d, dict) or key not in d:
        raise ArtifactError("missing key in the artifact", key=f"{where}.{key}" if where else key)
    return d[key]


def rebuild_network(art: dict[str, Any]) -> NetworkRebuilt:
    """Members, network, coordinator and initial state of a network artifact.

    Raises
    ------
    ArtifactError
        Naming the key of malformed content.
    """
    try:
        return _rebuild(art)
    except ArgumentError as exc:
        raise ArtifactError(exc.detail, key=exc.argument) from None


def _coordinator(c: Any, net: NetworkModel, saturation: float | None, u_eq: np.ndarray) -> NetworkCoordinator:
    """``controller`` of a network: the coordinator, by the code that wrote it (:mod:`synth.controllers.codec`)."""
    if not isinstance(c, dict):
        raise ArtifactError(f"expected an object, found {c!r:.60}", key="controller")
    try:
        kind = codec.controller_type(c)
        if kind != NetworkCoordinator.TAG:
            raise ArtifactError(f"expected the network's coordinator ({NetworkCoordinator.TAG!r}), found {kind!r}",
                                key="controller.type")
        return NetworkCoordinator.from_json(c, states=net.states, inputs=net.inputs, saturation=saturation, u_eq=u_eq)
    except ArgumentError as exc:
        raise ArtifactError(exc.detail, key=f"controller.{exc.argument}") from None


def _member(desc: Any, nm: Any, i: int) -> Member:
    where, at = f"plant.members[{i}]", f"network.members[{i}]"
    kind = _get(desc, "model", where)
    plant = None
    if kind in PLANTS:
        plant = build_plant(kind, desc.get("param_set"), desc.get("params") or {})
        lin = plant.printed_model() if desc.get("linearization") == "printed" else plant.linearize()
        if lin is None:
            raise ArtifactError(f"model {kind!r} has no printed linear model", key=f"{where}.linearization")
        x_eq, u_eq = (np.asarray(v, float).ravel() for v in plant.equilibrium())
        A, B = lin.A, lin.B
    elif kind == "linear":
        A = as_matrix(_get(desc, "A", where), f"{where}.A")
        B = as_matrix(_get(desc, "B", where), f"{where}.B", shape=(A.shape[0], None))
        x_eq, u_eq = None, None
    else:
        raise ArtifactError(f"expected \"linear\" or a built-in model but found {kind!r}", key=f"{where}.model")
    op = desc.get("operating_point")
    if op is not None and not isinstance(op, dict):
        raise ArtifactError(f"expected an object {{x, u}}, found {op!r:.60}", key=f"{where}.operating_point")
    x_eq, u_eq = (op or {}).get("x", x_eq), (op or {}).get("u", u_eq)
    n, m = A.shape[0], B.shape[1]
    names = {}
    if isinstance(desc.get("state_names"), list) and len(desc["state_names"]) == n:
        names["state_names"] = tuple(desc["state_names"])
    if isinstance(desc.get("input_names"), list) and len(desc["input_names"]) == m:
        names["input_names"] = tuple(desc["input_names"])
    model = LinearModel(A, B, None, **names)
    name = nm.get("name") if isinstance(nm, dict) and isinstance(nm.get("name"), str) else f"member {i + 1}"
    keys = {"E": f"{at}.E", "F": f"{at}.F", "x0": f"{at}.x0", "x_eq": f"{where}.operating_point.x",
            "u_eq": f"{where}.operating_point.u"}
    try:
        return Member(model, _get(nm, "E", at), _get(nm, "F", at), _get(nm, "x0", at), name=name, plant=plant,
                      x_eq=x_eq, u_eq=u_eq)
    except ArgumentError as exc:
        raise ArtifactError(exc.detail, key=keys.get(exc.argument, at)) from None


def _rebuild(art: dict[str, Any]) -> NetworkRebuilt:
    for key in ("method", "status", "model", "controller", "sampling_period", "plant", "network"):
        _get(art, key, "")
    T = art["sampling_period"]
    if isinstance(T, bool) or not isinstance(T, (int, float)) or T <= 0:
        raise ArtifactError(f"expected a period > 0 (a network is sampled), found {T!r}", key="sampling_period")
    descs = _get(art["plant"], "members", "plant")
    nms = _get(art["network"], "members", "network")
    if not isinstance(descs, list) or not isinstance(nms, list) or len(descs) != len(nms) or len(descs) < 2:
        raise ArtifactError("expected one description per member (at least two) in plant.members and "
                            "network.members", key="network.members")
    members = tuple(_member(d, nm, i) for i, (d, nm) in enumerate(zip(descs, nms)))
    net = network_model(members, T)
    mdl = art["model"]
    A = as_matrix(_get(mdl, "A", "model"), "model.A")
    B = as_matrix(_get(mdl, "B", "model"), "model.B", shape=(A.shape[0], None))
    names = {}
    if isinstance(mdl.get("state_names"), list) and len(mdl["state_names"]) == A.shape[0]:
        names["state_names"] = tuple(mdl["state_names"])
    if isinstance(mdl.get("input_names"), list) and len(mdl["input_names"]) == B.shape[1]:
        names["input_names"] = tuple(mdl["input_names"])
    model = LinearModel(A, B, None, **names)
    x_eq = np.concatenate([mb.x_eq for mb in members])
    u_eq = np.concatenate([mb.u_eq for mb in members])
    ctrl = None
    c = art["controller"]
    if c is not None:
        ctrl = _coordinator(c, net, (art.get("simulation") or {}).get("saturation"), u_eq)
    x0 = np.concatenate([mb.x0 for mb in members])
    return NetworkRebuilt(art, model, discretize(model, T), None, x_eq, u_eq, ctrl, x0, (), members, net,
                          net.x0.copy())


# --------------------------------------------------------------------------------------------
# Simulation
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class NetworkRun:
    """The members' plants under the coordinator (:func:`simulate_network`).

    Attributes
    ----------
    trajectory : Trajectory
        States and inputs of every member side by side (absolute for a nonlinear run).
    served : tuple of int
        The member served at each sample.
    nonlinear : bool
    """

    trajectory: Trajectory
    served: tuple[int, ...]
    nonlinear: bool

    def shares(self, members: int) -> np.ndarray:
        """Fraction of the samples each member held the channel."""
        counts = np.bincount(np.asarray(self.served, int), minlength=members)
        return counts / max(1, len(self.served))


def continuous_cost(rb: NetworkRebuilt) -> QuadraticCost:
    """``sum_m |E_m dx_m + F_m du_m|^2`` on the members' states and inputs side by side."""
    return QuadraticCost.from_output(scipy.linalg.block_diag(*[mb.E for mb in rb.members]),
                                     scipy.linalg.block_diag(*[mb.F for mb in rb.members]))


def sampled_cost(rb: NetworkRebuilt) -> QuadraticCost:
    """``sum_m [x_m; v_m]' Wd_m [x_m; v_m]`` on ``(x, v)`` side by side (Theorem 2 per member)."""
    net = rb.network
    nx, q = net.states[-1][1], net.q
    W = np.zeros((nx + net.modes * q, nx + net.modes * q))
    for m, c in enumerate(net.member_costs):
        idx = np.concatenate([np.arange(*net.states[m]), nx + np.arange(m * q, (m + 1) * q)])
        W[np.ix_(idx, idx)] += c.W
    return QuadraticCost(W, nx)


def horizon(rb: NetworkRebuilt, round_robin: sc.ScheduleSearch | None = None) -> float:
    """The spec's ``t_final``, or the time in which the round robin's closed loop decays by
    ``e^-HORIZON_DECAY`` (2 to 600 s)."""
    sim = rb.art.get("simulation") or {}
    if sim.get("t_final"):
        return float(sim["t_final"])
    net = rb.network
    rr = round_robin if round_robin is not None else sc.best_round_robin(net.A, net.B, net.costs, net.x0)
    T = net.period
    sol = rr.solution
    if sol is None or not 0 < sol.monodromy_radius < 1:
        return float(np.clip(200 * T, 2.0, 600.0))
    rate = -np.log(sol.monodromy_radius) / (len(sol.schedule) * T)
    return float(np.clip(np.ceil(HORIZON_DECAY / rate / T) * T, 2.0, 600.0))


def simulate_network(rb: NetworkRebuilt, *, t_final: float, nonlinear: bool = False,
                     saturation: float | None = None, noise_std=None, seed: int = 0,
                     x0: np.ndarray | None = None) -> NetworkRun:
    """The members' continuous plants under the coordinator, inputs held between samples.

    ``nonlinear``: each built-in member's nonlinear model (the others linear), in absolute
    coordinates, a run stopping when a pendulum angle passes pi/2; else the members' linear
    models in deviations.  ``x0``: the members' absolute states side by side (default the
    artifact's).  The cost is the members' continuous cost integrated along the run, and with
    neither saturation nor noise also summed exactly per sample (Theorem 2).
    """
    ctrl = rb.controller
    coord = NetworkCoordinator(ctrl.gains, ctrl.lyapunov, ctrl.states, ctrl.inputs, saturation=saturation,
                               u_eq=rb.u_eq)
    x_abs = rb.x0 if x0 is None else np.asarray(x0, float)
    W = continuous_cost(rb)
    Wd = sampled_cost(rb) if noise_std is None else None
    if nonlinear:
        net = rb.network
        blocks = [(slice(*net.states[m]), slice(m * net.q, (m + 1) * net.q), mb) for m, mb in enumerate(rb.members)]

        def f(x, u):
            out = np.empty_like(x)
            for xs, us, mb in blocks:
                out[xs] = (mb.plant.dynamics(x[xs], u[us]) if mb.plant is not None
                           else mb.model.A @ x[xs] + mb.model.B @ u[us])
            return out

        limits = {net.states[m][0] + type(mb.plant).ANGLE_STATES[0]: np.pi / 2
                  for m, mb in enumerate(rb.members) if mb.plant is not None and type(mb.plant).ANGLE_STATES}
        tr = simulate(f, coord, x_abs, t_final=t_final, period=rb.network.period, x_eq=rb.x_eq, u_eq=rb.u_eq,
                      n_inputs=rb.u_eq.size, cost=W, sampled_cost=Wd, saturation=saturation, noise_std=noise_std,
                      seed=seed, angle_limits=limits, converge_tol=1e-2, time_budget=SIMULATION_BUDGET)
    else:
        tr = simulate(rb.model, coord, x_abs - rb.x_eq, t_final=t_final, period=rb.network.period, cost=W,
                      sampled_cost=Wd, saturation=saturation, noise_std=noise_std, seed=seed,
                      time_budget=SIMULATION_BUDGET)
    # the simulator records no mode for a controller with memory: the coordinator kept the schedule
    served = tuple(coord.served)
    mode = np.zeros(tr.t.size, int)
    if served:
        k = np.minimum((tr.t / rb.network.period + 1e-9).astype(int), len(served) - 1)
        mode = np.asarray(served, int)[k]
    tr = dataclasses.replace(tr, mode=mode, switches=int(np.count_nonzero(np.diff(served))) if served else 0,
                             saturated=tr.saturated or coord.saturated)
    return NetworkRun(tr, served, nonlinear)


# --------------------------------------------------------------------------------------------
# Rows
# --------------------------------------------------------------------------------------------

def _finite_figure(c: Check) -> Check:
    v = c.value
    if isinstance(v, (float, np.floating)) and not np.isfinite(v):
        return dataclasses.replace(c, value=str(float(v)))
    return c


def _rel(a: float | None, b: float | None) -> float:
    if a is None or b is None or not (np.isfinite(a) and np.isfinite(b)):
        return 0.0 if a == b or (a is not None and b is not None and not np.isfinite(a) and not np.isfinite(b)) \
            else np.inf
    return abs(a - b) / max(abs(b), 1e-300)


def _match(name: str, stored, again, *, rtol: float, detail: str = "") -> Check:
    rel = _rel(None if stored is None else float(stored), None if again is None else float(again))
    shown = (f"stored {'none' if stored is None else f'{stored:.8g}'}, re-derived "
             f"{'none' if again is None or not np.isfinite(again) else f'{again:.8g}'}")
    return Check(name, rel, f"<= {rtol:g} (relative)", bool(rel <= rtol), shown + (f"; {detail}" if detail else ""))


def _same(stored: Any, again: Any, rtol: float) -> bool:
    """A stored field equals its re-derived value: numbers to ``rtol`` (integers and flags exactly),
    lists element by element, anything else exactly."""
    if isinstance(again, (list, tuple)):
        return (isinstance(stored, list) and len(stored) == len(again)
                and all(_same(a, b, rtol) for a, b in zip(stored, again)))
    if isinstance(again, bool) or isinstance(stored, bool) or again is None or isinstance(again, str):
        return stored == again and type(stored) is type(again)
    if isinstance(again, (int, np.integer)):
        return isinstance(stored, int) and not isinstance(stored, bool) and stored == int(again)
    if isinstance(stored, bool) or not isinstance(stored, (int, float)):
        return False
    return _rel(float(stored), float(again)) <= rtol


def _fields(row: Check, stored: Any, again: dict[str, Any], where: str, *,
            rtol: float = tolerances.REDERIVED_COST) -> Check:
    """``row``, failed when a field of the stored entry ``where`` differs from its re-derived value
    (:func:`_same`): every field the artifact states there is compared, not only the row's figure."""
    if not isinstance(stored, dict):
        return row
    bad = [k for k, v in again.items() if k in stored and not _same(stored[k], v, rtol)]
    if not bad:
        return row
    said = "; ".join(f"stored {where}.{k} = {str(stored[k])[:40]}, re-derived {str(again[k])[:40]}" for k in bad)
    return dataclasses.replace(row, passed=False, detail=f"{row.detail}; {said}")


def _cost(v) -> float | None:
    return None if v is None or not np.isfinite(v) else float(v)


def network_checks(rb: NetworkRebuilt) -> list[Check]:
    """Every row of a network artifact (module docstring); absurd content gives failing rows, a figure
    that is not finite is reported as text."""
    return [_finite_figure(c) for c in _rows(rb)]


def _rows(rb: NetworkRebuilt) -> list[Check]:
    art, net = rb.art, rb.network
    rows: list[Check] = []
    # --- the models ---------------------------------------------------------------------
    blk_A = scipy.linalg.block_diag(*[mb.model.A for mb in rb.members])
    blk_B = scipy.linalg.block_diag(*[mb.model.B for mb in rb.members])
    if rb.model.A.shape == blk_A.shape and rb.model.B.shape == blk_B.shape:
        err = max(float(np.abs(rb.model.A - blk_A).max()), float(np.abs(rb.model.B - blk_B).max()))
    else:
        err = np.inf
    scale = max(1.0, float(np.abs(blk_A).max()))
    rows.append(Check("model = the members' plants side by side (block-diagonal A, B)", err,
                      f"<= {1e-12 * scale:.3g}", err <= 1e-12 * scale,
                      "each member rebuilt from plant.members (built-in: parameters and linearization)"))
    disc = art.get("discretization") or {}
    try:
        Ad = as_matrix(disc.get("Ad"), "discretization.Ad", shape=rb.design_model.A.shape)
        Bd = as_matrix(disc.get("Bd"), "discretization.Bd", shape=rb.design_model.B.shape)
        err = max(float(np.abs(Ad - rb.design_model.A).max()), float(np.abs(Bd - rb.design_model.B).max()))
    except ArgumentError:
        err = np.inf
    rows.append(Check("sampled model is the exact discretization, every member on its own channel [seed 002 eq. (59)]",
                      err, f"<= {1e-10 * scale:.3g}", err <= 1e-10 * scale,
                      f"T = {net.period:g} s; the shared channel's modes are checked next"))
    rows.append(_modes_row(art, net))
    rows.append(_layout_row(art, net))

    # --- the certificate ---------------------------------------------------------------
    ctrl = rb.controller
    L, budget, setting_rows = _periodic_settings(art, net)
    refs = nh.network_references(net, max_length=L, budget=budget, starts=0)
    rr = refs.round_robin
    rate = nh.margin_rate(rr)
    margin = tolerances.LM_MARGIN * rate
    A, B = np.stack(net.A), np.stack(net.B)
    factors = list(net.factors)
    # the certificate re-checks itself on the network's modes, with the margin of the round robin's rate
    rows += certificate_of(rb).recheck(net.A, net.B, factors, margin_rate=rate)
    with np.errstate(all="ignore"):
        guaranteed = float(np.min(ctrl.values(net.x0)))
    costs = art.get("costs") or {}
    stored_g = costs.get("guaranteed")
    rows.append(_match("guaranteed cost = min_i xi0' P_i xi0 [(76)]", stored_g, guaranteed, rtol=1e-9,
                       detail="xi0: the members' initial deviations, no input held yet"))
    rows.append(_per_mode_row(costs, net))

    # --- the references ------------------------------------------------------------------
    refs_rows, refs = _reference_rows(rb, refs, costs)
    rows += setting_rows + refs_rows
    rows.append(Check("guarantee <= round robin [seed 002 section 4]", guaranteed / rr.cost if np.isfinite(rr.cost)
                      else np.inf, f"<= 1 + {tolerances.SDP_COST:g}",
                      bool(guaranteed <= rr.cost * (1 + tolerances.SDP_COST)),
                      f"guaranteed {guaranteed:.6g}, best round robin {rr.cost:.6g} "
                      f"(schedule {_names(rr.schedule, rb)})"))
    # the grid / search rows of one plant, on the per-mode data: they read the artifact, the time base and
    # design_model.A / .B, which coupled_riccati_problem takes per mode (stacked) as well as common
    rows += evaluation_rows(SimpleNamespace(art=art, time=TimeBase.sampled(net.period),
                                            design_model=SimpleNamespace(A=A, B=B)),
                            factors, margin, net.x0)
    rows.append(_modes_radius_row(art, net, ctrl))

    # --- simulations ---------------------------------------------------------------------
    sim_rows, simulated = _simulation_rows(rb, rr, refs, guaranteed)
    rows += sim_rows
    ded = refs["dedicated"].total
    ro = costs.get("rollout") if isinstance(costs.get("rollout"), dict) else {}
    named = {"guarantee": guaranteed, "round robin": rr.cost, "best periodic": refs["best_periodic"].cost,
             "relaxed-DP bound": refs["relaxed_dp"].bound, "rollout bound": ro.get("bound"), **simulated}
    finite = {k: v for k, v in named.items() if v is not None and np.isfinite(v)}
    low = min(finite.values()) if finite else np.inf
    rows.append(Check("dedicated channels <= every cost (lower bound)", ded / low if low > 0 else np.inf,
                      "<= 1 + 1e-9", bool(ded <= low * (1 + 1e-9)),
                      f"dedicated {ded:.6g}; " + ", ".join(f"{k} {v:.6g}" for k, v in finite.items())))
    return rows


def certificate_of(rb: NetworkRebuilt) -> NetworkCertificate:
    """The artifact's network certificate: its ``certificates`` entry read back with the coordinator's
    gains, Lyapunov matrices and ``controller.metzler``.

    Raises
    ------
    ArgumentError
        Naming the artifact's key (``controller.metzler``, ``certificates.lift.eps``) on bad content
        (``synth verify`` reports it as a failing row).
    """
    ctrl, N = rb.controller, rb.network.modes
    Pi = as_matrix(rb.art["controller"]["metzler"], "controller.metzler", shape=(N, N))
    try:
        return NetworkCertificate.from_json(rb.art.get("certificates") or {}, gains=ctrl.gains,
                                            lyapunov=ctrl.lyapunov, metzler=Pi)
    except ArgumentError as exc:
        raise ArgumentError(exc.detail, argument=f"certificates.{exc.argument}") from None


def _names(schedule, rb: NetworkRebuilt) -> str:
    if schedule is None:
        return "none"
    if len(schedule) > 2 * len(rb.members):
        return "members " + " ".join(str(i + 1) for i in schedule)  # a long schedule, compactly
    return ", ".join(rb.members[i].name for i in schedule)


def _modes_row(art: dict, net: NetworkModel) -> Check:
    """The stored ``discretization.modes`` against the augmented model re-derived from the members."""
    modes = (art.get("discretization") or {}).get("modes")
    if not isinstance(modes, list) or len(modes) != net.modes:
        return Check("augmented model re-derived from the members [network model]", "missing",
                     f"<= {tolerances.NETWORK_MODEL:g}", False, f"expected {net.modes} entries in discretization.modes")
    worst = 0.0
    parts = []
    for i, md in enumerate(modes):
        try:
            Ai = as_matrix(md.get("A"), f"discretization.modes[{i}].A", shape=(net.n, net.n))
            Bi = as_matrix(md.get("B"), f"discretization.modes[{i}].B", shape=(net.n, net.q))
            Ei = as_matrix(md.get("E"), f"discretization.modes[{i}].E", shape=(None, net.n))
            Fi = as_matrix(md.get("F"), f"discretization.modes[{i}].F", shape=(Ei.shape[0], net.q))
        except (ArgumentError, AttributeError) as exc:
            return Check("augmented model re-derived from the members [network model]", "malformed",
                         f"<= {tolerances.NETWORK_MODEL:g}", False, str(exc))
        scale = max(1.0, float(np.abs(net.A[i]).max()))
        e_ab = max(float(np.abs(Ai - net.A[i]).max()), float(np.abs(Bi - net.B[i]).max())) / scale
        L = np.hstack([Ei, Fi])
        W = net.costs[i].W
        e_w = float(np.abs(L.T @ L - W).max()) / max(float(np.abs(W).max()), 1e-300)
        worst = max(worst, e_ab, e_w)
        parts.append(f"mode {i + 1}: A_i, B_i {e_ab:.2g}, [E_i F_i]'[E_i F_i] {e_w:.2g}")
    return Check("augmented model re-derived from the members [network model, Theorem 2 per member]", worst,
                 f"<= {tolerances.NETWORK_MODEL:g} (relative)", bool(worst <= tolerances.NETWORK_MODEL),
                 "; ".join(parts))


def _layout_row(art: dict, net: NetworkModel) -> Check:
    """``network.members[i].states`` / ``.inputs``: each member's slices of the augmented state, as the
    network model lays them out again."""
    stored = (art.get("network") or {}).get("members") or []
    row = Check("members' state and held-input slices as the network model lays them out", 0.0, "equal", True,
                ", ".join(f"{m.name} states {net.states[i][0]}..{net.states[i][1] - 1}, input "
                          f"{net.inputs[i][0]}..{net.inputs[i][1] - 1}" for i, m in enumerate(net.members)))
    for i in range(net.modes):
        entry = stored[i] if i < len(stored) else None
        row = _fields(row, entry, {"states": list(net.states[i]), "inputs": list(net.inputs[i]),
                                   "name": net.members[i].name}, f"network.members[{i}]")
    return dataclasses.replace(row, value=0.0 if row.passed else 1.0)


def _per_mode_row(costs: dict, net: NetworkModel) -> Check:
    """``costs.per_mode``: each member served for ever, its sampled LQR cost from xi0 (none without a
    stabilizing solution: the others' held inputs stay)."""
    again = []
    for i in range(net.modes):
        with np.errstate(all="ignore"):
            sol = single_mode_solution(LinearModel(net.A[i], net.B[i], net.period), net.costs[i])
        again.append(None if sol is None else float(net.x0 @ sol[0] @ net.x0))
    row = Check("single-mode costs re-derived (each member served for ever)", 0.0,
                f"<= {tolerances.REDERIVED_COST:g}", True,
                ", ".join("none" if c is None else f"{c:.8g}" for c in again))
    row = _fields(row, costs, {"per_mode": again}, "costs")
    return dataclasses.replace(row, value=0.0 if row.passed else 1.0)


def _modes_radius_row(art: dict, net: NetworkModel, ctrl: NetworkCoordinator) -> Check:
    """``network.modes``: each mode's closed-loop spectral radius and "stable alone"."""
    stored = (art.get("network") or {}).get("modes") or []
    worst, ok, parts = 0.0, len(stored) == net.modes, []
    for i in range(net.modes):
        with np.errstate(all="ignore"):
            M = net.A[i] - net.B[i] @ ctrl.gains[i]
            r = float(np.abs(np.linalg.eigvals(M)).max()) if np.all(np.isfinite(M)) else np.inf
        alone = "yes" if r < 1 else "no"
        s = stored[i] if i < len(stored) and isinstance(stored[i], dict) else {}
        rel = _rel(s.get("spectral_radius"), r)
        worst = max(worst, rel)
        ok = ok and rel <= 1e-9 and s.get("stable_alone") == alone
        parts.append(f"member {i + 1} served for ever: radius {r:.6g}, stable alone: {alone}")
    return Check("closed loop of each mode alone (A_i - B_i K_i)", worst, "<= 1e-09, stable alone as stored",
                 bool(ok), "; ".join(parts))


def _periodic_settings(art: dict, net: NetworkModel) -> tuple[int, int, list[Check]]:
    """``design.periodic_max_length`` and ``design.periodic_budget`` of the artifact, each capped before use
    (a failing row naming the key, and the default in its place, when out of range)."""
    design = art.get("design") or {}
    rows = []
    L = design.get("periodic_max_length")
    if L is None:
        L = nh.periodic_length(net.modes)
    elif isinstance(L, bool) or not isinstance(L, int) or not 1 <= L <= sc.MAX_PERIOD:
        rows.append(Check("design.periodic_max_length within the library's limit", str(L), f"1..{sc.MAX_PERIOD}",
                          False, f"design.periodic_max_length: expected an integer in 1..{sc.MAX_PERIOD} (MAX_PERIOD); "
                          "the default is re-derived instead"))
        L = nh.periodic_length(net.modes)
    budget = design.get("periodic_budget")
    if budget is None:
        budget = nh.PERIODIC_BUDGET
    elif isinstance(budget, bool) or not isinstance(budget, int) or not 1 <= budget <= VERIFY_MAX_BUDGET:
        rows.append(Check("design.periodic_budget within verify's limit", str(budget), f"1..{VERIFY_MAX_BUDGET}",
                          False, f"design.periodic_budget: expected an integer in 1..{VERIFY_MAX_BUDGET} "
                          "(VERIFY_MAX_BUDGET); the default is re-derived instead"))
        budget = nh.PERIODIC_BUDGET
    return int(L), int(budget), rows


def _reference_rows(rb: NetworkRebuilt, refs: nh.NetworkReferences, costs: dict) -> tuple[list[Check], dict]:
    rr = refs.round_robin
    rows = []
    ded = refs.dedicated
    net_entry = rb.art.get("network") or {}
    rows.append(_fields(_match("dedicated channels re-derived (sampled LQR per member, a lower bound)",
                               costs.get("dedicated"), ded.total, rtol=tolerances.REDERIVED_COST,
                               detail="per member " + ", ".join(f"{c:.6g}" for c in ded.costs)),
                        net_entry.get("dedicated"), {"per_member": [float(c) for c in ded.costs]}, "network.dedicated"))
    how = (f"every cyclic order ({len(rr.evaluated)})" if rr.method == "exhaustive" else
           f"local search, {len(rr.evaluated)} orders tried, stopped by {rr.stopped_by}")
    rr_again = {"schedule": None if rr.schedule is None else list(rr.schedule),
                "monodromy_radius": None if rr.solution is None else float(rr.solution.monodromy_radius),
                "search": rr.method, "orders_tried": len(rr.evaluated), "stopped_by": rr.stopped_by}
    rows.append(_fields(_match("round robin re-derived (periodic Riccati, best start)", costs.get("round_robin"),
                               _cost(rr.cost), rtol=tolerances.REDERIVED_COST,
                               detail=f"schedule {_names(rr.schedule, rb)}; {how}"),
                        net_entry.get("round_robin"), rr_again, "network.round_robin"))
    bp_stored = costs.get("best_periodic") or {}
    bp = refs.best_periodic
    L = refs.max_length
    same = (bp_stored.get("schedule") is None and bp.schedule is None) or (
        bp.schedule is not None and list(bp.schedule) == bp_stored.get("schedule"))
    searched = (f"every period <= {bp.complete_length}, up to {bp.longest} ({len(bp.evaluated) - bp.seeded} solved, "
                f"budget {refs.budget}, stopped by {bp.stopped_by}) and {bp.seeded} seeds from the "
                f"{refs.seed_source} sequence")
    seeds = f", then {bp.seeded} seeds" if bp.seeded else ""
    row = _match(f"best periodic schedule re-derived (periods enumerated up to {min(L, bp.longest)}{seeds}; "
                 "periodic Riccati)", bp_stored.get("cost"),
                 _cost(bp.cost), rtol=tolerances.REDERIVED_COST,
                 detail=f"period {0 if bp.schedule is None else len(bp.schedule)}: {_names(bp.schedule, rb)}; "
                        f"{searched}")
    if not same:
        row = dataclasses.replace(row, passed=False,
                                  detail=row.detail + f"; stored schedule {bp_stored.get('schedule')}")
    rows.append(_fields(row, bp_stored, {
        "max_length": refs.max_length, "budget": refs.budget,
        "period": None if bp.schedule is None else len(bp.schedule), "complete_length": bp.complete_length,
        "longest": bp.longest, "considered": bp.considered, "solved": len(bp.evaluated) - bp.seeded,
        "seeded": bp.seeded, "seed_source": refs.seed_source, "stopped_by": bp.stopped_by}, "costs.best_periodic"))
    dp = refs.relaxed_dp
    dp_stored = costs.get("relaxed_dp") or {}
    rows.append(_fields(_match("relaxed-DP coordinator: certified bound re-derived [Zhang, Hu, Abate 2009]",
                               dp_stored.get("bound"), _cost(dp.bound), rtol=tolerances.REDERIVED_COST,
                               detail=f"{len(dp.modes)} virtual modes, {dp.iterations} iterations, stopped: "
                                      f"{dp.stopped_by} (at most {dp.max_set} quadratics); value "
                                      f"{'none' if _cost(dp.value) is None else f'{dp.value:.8g}'}, "
                                      f"status {dp.status}"),
                        dp_stored, {"value": _cost(dp.value), "status": dp.status, "virtual_modes": len(dp.modes),
                                    "iterations": dp.iterations, "steps": refs.steps, "stopped_by": dp.stopped_by,
                                    "max_set": dp.max_set}, "costs.relaxed_dp"))
    cert = dp.certificate
    dp_sim = None
    if cert is not None and cert.lyapunov:
        chk = check_lm_h2_lmi(np.array(cert.A), np.array(cert.B), cert.outputs, cert.gains, cert.lyapunov,
                              cert.metzler, discrete=True)
        rows.append(Check("relaxed-DP certificate: Lyapunov-Metzler inequalities on its virtual modes [Theorem 3]",
                          float(min(chk.lmi_margin)), f">= {min(chk.lmi_required):.3g}", bool(chk.passed),
                          f"P_h > 0: {all(chk.lyapunov_positive)}; {len(cert.lyapunov)} virtual modes"))
        dp_sim = refs.relaxed_dp_simulated.cost
        rows.append(_match("relaxed-DP coordinator: simulated cost re-derived (exact sampled sum)",
                           dp_stored.get("simulated"), dp_sim, rtol=tolerances.REDERIVED_COST,
                           detail=f"{refs.steps} steps; bound {dp.bound:.6g}"))
    rows += _rollout_rows(rb, refs, costs)
    return rows, {"dedicated": ded, "best_periodic": bp, "relaxed_dp": dp, "relaxed_dp_simulated": dp_sim}


def _rollout_rows(rb: NetworkRebuilt, refs: nh.NetworkReferences, costs: dict) -> list[Check]:
    """``costs.rollout``: the bound re-derived from the stored base schedule, the simulated cost and the
    random starts re-derived, and the bound against the best periodic schedule found."""
    net = rb.network
    stored = costs.get("rollout")
    bp = refs.best_periodic
    if stored is None:
        ok = bp.solution is None
        return [Check("rollout coordinator on the best periodic schedule [Antunes, Heemels 2014]", "none",
                      "present when a periodic schedule stabilizes", ok,
                      "no stabilizing periodic schedule" if ok else "costs.rollout missing")]
    if not isinstance(stored, dict):
        return [Check("rollout coordinator on the best periodic schedule [Antunes, Heemels 2014]", "malformed",
                      "an object", False, "costs.rollout")]
    rows = []
    base = stored.get("base_schedule")
    try:
        if (not isinstance(base, list) or not 1 <= len(base) <= sc.MAX_PERIOD
                or not all(isinstance(i, int) and not isinstance(i, bool) and 0 <= i < net.modes for i in base)):
            raise ArgumentError(f"expected 1..{sc.MAX_PERIOD} member indices in 0..{net.modes - 1}",
                                argument="costs.rollout.base_schedule")
        sched = tuple(base)
        ro = sc.rollout(net.A, net.B, net.costs, sched, net.x0)
    except ArgumentError as exc:
        return [Check("rollout bound re-derived from its base schedule", "malformed", "a stabilizing schedule",
                      False, f"{exc.argument}: {exc.detail}")]
    rows.append(_match("rollout coordinator: bound re-derived from its base schedule [Antunes, Heemels 2014]",
                       stored.get("bound"), _cost(ro.bound), rtol=tolerances.REDERIVED_COST,
                       detail=f"base period {len(sched)}, base cost {ro.base_cost:.8g}; {len(ro.modes)} virtual modes "
                              "(member, base phase); certificate: the base schedule's value function"))
    ok = ro.bound <= ro.base_cost * (1 + 1e-12) and ro.bound <= bp.cost * (1 + 1e-9)
    rows.append(Check("rollout bound <= best periodic schedule found", ro.bound / bp.cost if np.isfinite(bp.cost)
                      else np.inf, "<= 1 + 1e-9", bool(ok),
                      f"rollout {ro.bound:.8g}, its base {ro.base_cost:.8g}, best periodic {bp.cost:.8g}"))
    steps = (stored.get("steps")
             if isinstance(stored.get("steps"), int) and 0 < stored["steps"] <= nh.MAX_SIMULATION_STEPS
             else refs.steps)
    sim = sc.simulate_coordinator(net.A, net.B, net.costs, ro.lyapunov, ro.modes, ro.gains, net.x0, steps=steps)
    row = _match("rollout coordinator: simulated cost re-derived (exact sampled sum)", stored.get("simulated"),
                 sim.cost, rtol=tolerances.REDERIVED_COST, detail=f"{steps} steps; bound {ro.bound:.8g}")
    if sim.cost > ro.bound * (1 + 1e-9):
        row = dataclasses.replace(row, passed=False, detail=row.detail + "; above its bound")
    rows.append(row)
    rs = stored.get("random_starts")
    if isinstance(rs, dict):
        count, seed = rs.get("count"), rs.get("seed")
        if isinstance(count, int) and not isinstance(count, bool) and 1 <= count <= nh.MAX_STARTS \
                and isinstance(seed, int) and not isinstance(seed, bool):
            st = nh.rollout_starts(net, ro, refs.steps, count, seed)
            ok = st.worst_vs_base <= 1 + 1e-9 and st.worst_vs_bound <= 1 + 1e-9
            rel = _rel(rs.get("worst_vs_base"), st.worst_vs_base)
            rows.append(Check(f"rollout from {count} random starts: cost <= base schedule's from each start",
                              st.worst_vs_base, "<= 1 + 1e-9, as stored", bool(ok and rel <= tolerances.REDERIVED_COST),
                              f"worst {st.worst_vs_base:.8g} (stored {rs.get('worst_vs_base')}), median "
                              f"{st.median_vs_base:.6g}, {st.below_base} of {count} strictly below; worst / bound "
                              f"{st.worst_vs_bound:.8g}; tails <= {st.max_tail:.2g} of the costs"))
        else:
            rows.append(Check("rollout random starts", "malformed", f"count in 1..{nh.MAX_STARTS}, integer seed",
                              False, "costs.rollout.random_starts.count / seed"))
    return rows


def _simulation_rows(rb: NetworkRebuilt, rr: sc.ScheduleSearch, refs: dict, guaranteed: float
                     ) -> tuple[list[Check], dict]:
    art, net, ctrl = rb.art, rb.network, rb.controller
    N = net.modes
    rows: list[Check] = []
    simulated: dict[str, float] = {}
    for name, M in (("gain", ctrl.gains), ("Lyapunov matrix", ctrl.lyapunov)):
        for i, X in enumerate(M):
            if not np.all(np.isfinite(X)) or (X.size and np.abs(X).max() > 1e150):
                rows.append(Check("coordinator simulated", "not simulated", "finite gains and Lyapunov matrices",
                                  False, f"{name} {i + 1} is absurd"))
                return rows, simulated
    names = [mb.name for mb in rb.members]
    # the coordinator on the sampled model, from xi0 (exact), against the stored network.simulated
    stored = (art.get("network") or {}).get("simulated") or {}
    steps = stored.get("steps") if isinstance(stored.get("steps"), int) and stored.get("steps") > 0 else \
        nh.simulation_steps(rr)
    disc = sc.simulate_coordinator(net.A, net.B, net.costs, ctrl.lyapunov, list(range(N)), ctrl.gains, net.x0,
                                   steps=steps)
    served = np.bincount(np.asarray(disc.modes, int), minlength=N)
    row = _match("coordinator on the sampled model from xi0: cost re-derived", stored.get("cost"), disc.cost,
                 rtol=tolerances.REDERIVED_COST, detail=f"{steps} steps; served " + ", ".join(
                     f"{n} {int(c)}" for n, c in zip(names, served)))
    head = stored.get("schedule_head")
    rows.append(_fields(row, stored, {
        "steps": steps, "served": [int(v) for v in served],
        "share": [float(v) / max(1, len(disc.modes)) for v in served],
        "schedule_head": [int(i) for i in disc.modes[:len(head)]] if isinstance(head, list) else None},
        "network.simulated"))
    simulated["coordinator (sampled)"] = disc.cost

    sim = art.get("simulation") or {}
    sat, noise, seed = sim.get("saturation"), sim.get("noise_std"), int(sim.get("seed") or 0)
    t_final = horizon(rb, rr)
    # the members' linear models as the certificate has them: no saturation, no noise
    lin = simulate_network(rb, t_final=t_final)
    tr = lin.trajectory
    shares = ", ".join(f"{n} {100 * s:.1f} %" for n, s in zip(names, lin.shares(N)))
    rows.append(Check("members' linear models under the coordinator: state converges", tr.final_deviation,
                      "<= 1e-3 peak", tr.status == CONVERGED,
                      f"{tr.status}; {len(lin.served)} samples of {net.period:g} s, each member's input held between "
                      "its slots", {"status": tr.status, "t_final": float(t_final),
                                    "served": [int(v) for v in np.bincount(lin.served, minlength=N)]}))
    slack = tolerances.COST_BOUND
    rows.append(Check("linear models: simulated cost <= guarantee [Theorem 3]", tr.cost / guaranteed, "<= 1",
                      bool(tr.cost <= guaranteed * (1 + slack)),
                      f"simulated {tr.cost:.6g}, guaranteed {guaranteed:.6g}",
                      {"simulated_cost": float(tr.cost), "guaranteed": float(guaranteed)}))
    rows.append(Check("linear models: simulated cost against the round robin", tr.cost / rr.cost, "reported", True,
                      f"simulated {tr.cost:.6g}, round robin {rr.cost:.6g}, best periodic "
                      f"{refs['best_periodic'].cost:.6g}; channel share {shares} (over {len(lin.served)} samples of "
                      f"{net.period:g} s)"))
    simulated["coordinator (linear models)"] = tr.cost
    if tr.sampled_cost is not None and tr.status != "diverged":
        rel = abs(tr.cost - tr.sampled_cost) / max(abs(tr.sampled_cost), 1e-300)
        rows.append(Check("integral of z'z equals the discrete sum, per member [seed 002 Theorem 2]", rel,
                          f"<= {tolerances.SAMPLED_COST:g}", rel <= tolerances.SAMPLED_COST,
                          f"integral {tr.cost:.8g}, sum {tr.sampled_cost:.8g}"))

    k = int(sim.get("random_initial_states", 20) or 0)
    if k:
        rows.append(_random_row(rb, k, seed, refs["best_periodic"], steps))

    # the members' own plants: nonlinear where built in, with the spec's saturation and noise
    built_in = [mb for mb in rb.members if mb.plant is not None]
    nonlinear = bool(built_in) and sim.get("nonlinear", True)
    if nonlinear or sat is not None or noise is not None:
        own = simulate_network(rb, t_final=t_final, nonlinear=nonlinear, saturation=sat, noise_std=noise, seed=seed)
        tn = own.trajectory
        nshare = ", ".join(f"{n} {100 * s:.1f} %" for n, s in zip(names, own.shares(N)))
        kinds = sorted({type(mb.plant).NAME for mb in built_in}) if nonlinear else []
        what = (f"nonlinear {', '.join(kinds)}" if nonlinear else "linear") + " members"
        extra = ", ".join(x for x in (f"saturation {sat:g}" if sat is not None else "",
                                      "measurement noise" if noise is not None else "") if x)
        what_run = what + (f" ({extra})" if extra else "")
        rows.append(Check(f"{what_run} under the coordinator: come to rest", tn.final_deviation,
                          "converged or settled", tn.status in (CONVERGED, SETTLED),
                          f"{tn.status}; channel share {nshare} (over {len(own.served)} samples of {net.period:g} s)"
                          + ("; inputs saturated" if tn.saturated else ""),
                          {"status": tn.status, "t_final": float(t_final),
                           "served": [int(v) for v in np.bincount(own.served, minlength=N)]}))
        # the guarantee is a property of the linear, unsaturated models: here the cost is reported (a static
        # friction bias, as the reaction wheel's, leaves a rest point off x_eq that costs for ever)
        rows.append(Check(f"{what}: simulated cost against the guarantee and the round robin",
                          tn.cost / guaranteed, "reported (the guarantee is for the linear models)", True,
                          f"simulated {tn.cost:.6g} (linear {tr.cost:.6g}), guaranteed {guaranteed:.6g}, "
                          f"round robin {rr.cost:.6g}, {tn.cost / rr.cost:.4g} of it",
                          {"simulated_cost": float(tn.cost), "guaranteed": float(guaranteed),
                           "round_robin": float(rr.cost)}))
    return rows, simulated


def _random_row(rb: NetworkRebuilt, k: int, seed: int, bp: sc.ScheduleSearch, steps: int) -> Check:
    """From ``k`` random member states (nothing held, |xi| as xi0): the coordinator's exact sampled cost
    against its guarantee, and against the best periodic schedule (the one of xi0, best start)."""
    net, ctrl = rb.network, rb.controller
    rng = np.random.default_rng(seed)
    scale = float(np.linalg.norm(net.x0)) or 1.0
    ratios, vs_bp = [], []
    for _ in range(k):
        x = net.augment([rng.standard_normal(mb.model.n) for mb in rb.members])
        x *= scale / np.linalg.norm(x)
        g = float(np.min(ctrl.values(x)))
        run = sc.simulate_coordinator(net.A, net.B, net.costs, ctrl.lyapunov, list(range(net.modes)), ctrl.gains,
                                      x, steps=steps)
        ratios.append(run.cost / g)
        if bp.solution is not None:
            vs_bp.append(run.cost / min(float(x @ P @ x) for P in bp.solution.P))
    worst = float(max(ratios))
    detail = f"worst simulated / guaranteed {worst:.6g}"
    if vs_bp:
        v = np.array(vs_bp)
        detail += (f"; against the best periodic schedule of xi0 (best start): median {np.median(v):.4g}, "
                   f"{int(np.sum(v < 1 - 1e-9))} of {k} below it, best {v.min():.4g}, worst {v.max():.4g}")
    return Check(f"{k} random initial states: simulated / guaranteed (sampled model)", worst,
                 f"<= 1 + {tolerances.COST_BOUND:g}", bool(worst <= 1 + tolerances.COST_BOUND), detail)


__all__ = ["NetworkRebuilt", "NetworkRun", "certificate_of", "continuous_cost", "horizon", "network_checks",
           "rebuild_network", "sampled_cost", "simulate_network"]
