"""Exact dynamic programming over a cycle: the control-level benchmark of the rule-based strategy
(DESIGN §3 "DP benchmark", §4.2).

Stages are the cycle's intervals; the states of an interval are MG1 mode, MG2 mode and ``n_speeds + 1``
speed-coupling values of ω_MG1 (:func:`dp_states`), one of them the rule-based trajectory's own, so that
DP ≤ rule holds exactly. The stage cost is the DC-bus energy exactly as :func:`solvers.simulate.simulate_dual`
computes it, plus penalties for trace misses that are reported separately; it does not depend on SOC, so the
recursion on the grid is exact (no interpolation of the cost-to-go). Consecutive intervals are coupled by the
rotors' kinetic energy and the mode shifts (:func:`transition_cost_j`). :func:`solve_dp` runs the recursion;
:func:`resimulate` and :func:`evaluate_dp` re-simulate the optimal policy with the battery and check that it
reproduces the DP's energy. Vectorised over the states and over a leading design axis; the only Python loop
is over time.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from formulations.cycle import DriveCycle
from formulations.demand import WheelDemand, wheel_demand
from formulations.errors import InputError
from formulations.planetary import MODE_DUAL, MODE_MG1, MODE_MG2, DualMotorPowertrain, coupling_speed_bounds
from formulations.strategy import RuleBasedStrategy
from formulations.units import J_PER_KWH
from formulations.vehicle import Vehicle
from solvers.simulate import ForcedPolicy, SimulationResult, regen_without_gain, simulate_dual
from solvers.split import SplitProblem, park_idle_sun, solve_split_grid

MODE_REST = -1  # pseudo-mode of the rotors at rest before and after the cycle (no shift counted)
DEFAULT_N_SPEEDS = 61
DEFAULT_MOTOR_EFFICIENCY = 0.9  # nominal η for rotor kinetic energy passing through a motor
DEFAULT_SHIFT_ENERGY_J = 50.0  # brake actuation per mode change (e.g. ~100 W for 0.5 s)
DEFAULT_SHORTFALL_PENALTY = 1e3  # J of cost per J of missed wheel energy
DEFAULT_OVERSPEED_PENALTY_J = 1e9  # per interval of a single mode beyond its motor's maximum speed
MAX_ROW_STEPS = 400_000  # states x designs x steps per simulate_dual call (bounds the memory)
_RECURSION_CHECK_REL = 1e-9


@dataclass(frozen=True)
class TransitionCosts:
    """Parameters of the transition cost between consecutive intervals (DESIGN §3).

    Attributes
    ----------
    inertia_mg1_kg_m2, inertia_mg2_kg_m2 : float
        Rotor inertias of MG1 and MG2, kg·m², ≥ 0.
    motor_efficiency : float
        Nominal efficiency η, in (0, 1], through which rotor kinetic energy passes.
    shift_energy_j : float
        Energy per mode change (brake actuation), J, ≥ 0.
    drivability_penalty_j : float
        Cost per mode change that is not energy (reported as a penalty), J, ≥ 0.
    """

    inertia_mg1_kg_m2: float
    inertia_mg2_kg_m2: float
    motor_efficiency: float = DEFAULT_MOTOR_EFFICIENCY
    shift_energy_j: float = DEFAULT_SHIFT_ENERGY_J
    drivability_penalty_j: float = 0.0

    def __post_init__(self) -> None:
        for name in ("inertia_mg1_kg_m2", "inertia_mg2_kg_m2", "shift_energy_j", "drivability_penalty_j"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise InputError(f"DP transition costs: {name} must be a finite number ≥ 0, got {value!r}")
        if not 0.0 < self.motor_efficiency <= 1.0:
            raise InputError(f"DP transition costs: motor_efficiency must be in (0, 1], got {self.motor_efficiency!r}")

    @classmethod
    def for_powertrain(cls, powertrain: DualMotorPowertrain, **overrides) -> TransitionCosts:
        """Transition costs with the rotor inertias of a powertrain's motors.

        Parameters
        ----------
        powertrain : DualMotorPowertrain
            Its motors' ``MotorSpec.rotor_inertia_kg_m2`` give the inertias.
        **overrides
            Other fields (``motor_efficiency``, ``shift_energy_j``, ``drivability_penalty_j``).

        Returns
        -------
        TransitionCosts
            The costs.
        """
        return cls(powertrain.mg1.spec.rotor_inertia_kg_m2, powertrain.mg2.spec.rotor_inertia_kg_m2, **overrides)

    @classmethod
    def zero(cls) -> TransitionCosts:
        """Transition costs that vanish: no coupling between steps, so the DP reduces to the per-step optimum.

        Returns
        -------
        TransitionCosts
            Zero inertias and shift energy, η = 1.
        """
        return cls(0.0, 0.0, 1.0, 0.0, 0.0)


def transition_cost_j(costs: TransitionCosts, mode_a, w1_a, w2_a, mode_b, w1_b, w2_b):
    """Cost of going from operating state a to state b at the next interval.

    The one function used by the recursion, by the rule's accounting and by the re-simulation check.

    Parameters
    ----------
    costs : TransitionCosts
        Inertias, nominal efficiency and shift costs.
    mode_a, mode_b : array_like of int
        Modes of the two states (``MODE_MG1``, ``MODE_MG2``, ``MODE_DUAL`` or ``MODE_REST``).
    w1_a, w2_a, w1_b, w2_b : array_like
        MG1 and MG2 speeds in the two states, rad/s. All six arrays broadcast together.

    Returns
    -------
    energy_j : ndarray
        Energy, J: Σ over the two rotors of ``max(ΔE/η, ΔE·η)`` plus ``shift_energy_j`` per mode change.
    penalty_j : ndarray
        ``drivability_penalty_j`` per mode change, J.

    Notes
    -----
    Each rotor's kinetic-energy change ``ΔE = ½·J·(ω_b² − ω_a²)`` passes through its motor: spinning up draws
    ΔE/η, spinning down returns ΔE·η. ``MODE_REST`` on either side is no shift. The cycle starts and ends with
    the rotors at rest, so over a cycle the lossless part of the kinetic-energy term telescopes to zero and
    what remains (the 1/η − η losses and the shifts) is what couples the steps; without it the DP would be
    the per-step optimum (tests/test_dp.py checks that limit exactly). The term counts the rotors' full
    energy change, part of which the rotating-mass factor δ of the road load also represents; both the DP
    and the rule are charged by this function, so their comparison is consistent.
    """
    eta = costs.motor_efficiency
    energy = 0.0
    for inertia, w_a, w_b in ((costs.inertia_mg1_kg_m2, w1_a, w1_b), (costs.inertia_mg2_kg_m2, w2_a, w2_b)):
        ke_a, ke_b = 0.5 * inertia * np.square(w_a), 0.5 * inertia * np.square(w_b)  # before broadcasting
        energy = energy + np.maximum(ke_b / eta - ke_a / eta, ke_b * eta - ke_a * eta)  # max(ΔE/η, ΔE·η)
    shift = is_shift(mode_a, mode_b)
    return energy + costs.shift_energy_j * shift, costs.drivability_penalty_j * shift


def is_shift(mode_a, mode_b):
    """Tell where two consecutive modes are a mode change.

    Parameters
    ----------
    mode_a, mode_b : array_like of int
        Modes of consecutive intervals; ``MODE_REST`` (before/after the cycle) is never a shift.

    Returns
    -------
    ndarray of bool
        True where the modes differ and neither is ``MODE_REST``, of the broadcast shape.
    """
    mode_a, mode_b = np.asarray(mode_a), np.asarray(mode_b)
    return (mode_a != mode_b) & (mode_a != MODE_REST) & (mode_b != MODE_REST)


def trajectory_transitions(costs: TransitionCosts, mode, omega_mg1, omega_mg2):
    """Total transition energy, penalty and number of shifts of trajectories, from rest to rest.

    Parameters
    ----------
    costs : TransitionCosts
        The transition costs.
    mode : array_like of int
        Mode of each interval, shape (n, T) (or (T,) for one trajectory).
    omega_mg1, omega_mg2 : array_like
        MG1 and MG2 speeds, rad/s, shape (n, T).

    Returns
    -------
    energy_j : ndarray
        Transition energy, J, shape (n,).
    penalty_j : ndarray
        Drivability penalty, J, shape (n,).
    shifts : ndarray of int
        Number of mode changes, shape (n,).
    """
    mode = np.atleast_2d(mode)
    n = mode.shape[0]
    rest_mode = np.full((n, 1), MODE_REST)
    zero = np.zeros((n, 1))
    m = np.concatenate([rest_mode, mode, rest_mode], axis=1)
    w1 = np.concatenate([zero, np.atleast_2d(omega_mg1), zero], axis=1)
    w2 = np.concatenate([zero, np.atleast_2d(omega_mg2), zero], axis=1)
    energy, penalty = transition_cost_j(costs, m[:, :-1], w1[:, :-1], w2[:, :-1], m[:, 1:], w1[:, 1:], w2[:, 1:])
    shifts = is_shift(m[:, :-1], m[:, 1:]).sum(axis=1)
    return energy.sum(axis=1), penalty.sum(axis=1), shifts


def state_modes(n_speeds: int, n_references: int = 0) -> np.ndarray:
    """Mode of each DP state.

    Parameters
    ----------
    n_speeds : int
        Number of grid states of speed coupling.
    n_references : int
        Number of extra speed-coupling states, one per reference trajectory (a policy's split points).

    Returns
    -------
    ndarray of int
        Shape (n_speeds + 3 + n_references,): ``MODE_MG1``, ``MODE_MG2``, then ``n_speeds + 1 + n_references``
        times ``MODE_DUAL`` (the grid, the rule's / eq. (26)'s point, the references' points).
    """
    return np.array([MODE_MG1, MODE_MG2] + [MODE_DUAL] * (n_speeds + 1 + n_references))


@dataclass
class DpStates:
    """Every state of every interval of each design: arrays (n_designs, n_steps, n_states).

    Attributes
    ----------
    mode : ndarray of int
        Mode of each state, shape (n_states,) (:func:`state_modes`).
    omega_mg1, omega_mg2 : ndarray
        Motor speeds of each state, rad/s.
    stage_energy_j : ndarray
        DC-bus energy of the interval in that state, J (finite everywhere).
    stage_penalty_j : ndarray
        Shortfall and overspeed penalties, J; +inf where the state does not exist.
    shortfall_j : ndarray
        Wheel energy demanded but not delivered, J.
    """

    mode: np.ndarray  # (S,)
    omega_mg1: np.ndarray
    omega_mg2: np.ndarray
    stage_energy_j: np.ndarray  # DC-bus energy of the interval in that state (finite everywhere)
    stage_penalty_j: np.ndarray  # shortfall/overspeed penalties; +inf where the state does not exist
    shortfall_j: np.ndarray

    @property
    def stage_cost_j(self) -> np.ndarray:
        """Stage energy plus penalties, J, (n_designs, n_steps, n_states)."""
        return self.stage_energy_j + self.stage_penalty_j


def _repeat_powertrain(powertrain: DualMotorPowertrain, n: int) -> DualMotorPowertrain:
    return DualMotorPowertrain(powertrain.mg1, powertrain.mg2, np.repeat(powertrain.k, n),
                               np.repeat(powertrain.i1, n), np.repeat(powertrain.i0, n))


def dp_states(
    cycle: DriveCycle,
    vehicle: Vehicle,
    powertrain: DualMotorPowertrain,
    strategy: RuleBasedStrategy,
    demand: WheelDemand,
    n_speeds: int,
    rule: SimulationResult | None = None,
    shortfall_penalty: float = DEFAULT_SHORTFALL_PENALTY,
    overspeed_penalty_j: float = DEFAULT_OVERSPEED_PENALTY_J,
    via_simulator: bool = False,
    references=(),
) -> DpStates:
    """Operating points and stage costs of all DP states of every interval.

    Parameters
    ----------
    cycle : DriveCycle
        The cycle.
    vehicle : Vehicle
        The vehicle.
    powertrain : DualMotorPowertrain
        The designs.
    strategy : RuleBasedStrategy
        Gives the regeneration rule and the split grid (``split_points``) of the eq. (26) state.
    demand : WheelDemand
        :func:`~formulations.demand.wheel_demand` of ``cycle`` and ``vehicle``, arrays (n_steps,).
    n_speeds : int
        Number of evenly spaced speed-coupling grid states.
    rule : SimulationResult, optional
        The rule-based run; where it is in speed coupling, its ω_MG1 is the extra state.
    shortfall_penalty : float
        Cost per J of missed wheel energy, J/J.
    overspeed_penalty_j : float
        Cost of a single mode beyond its motor's maximum speed, J per interval.
    via_simulator : bool
        Evaluate every state as its own ``simulate_dual`` row (the slower reference of the fast path).
    references : sequence
        Trajectories whose split points become states too, each with ``mode`` and ``omega_mg1_rad_s`` arrays
        (n_designs, n_steps) (a :class:`~solvers.simulate.ForcedPolicy` or a ``SimulationResult``): one more
        speed-coupling state per reference, its ω_MG1 where it is in speed coupling and the eq. (26) optimum
        elsewhere, so that each reference trajectory is a path of the DP (DP ≤ that policy, exactly).

    Returns
    -------
    DpStates
        Arrays (n_designs, n_steps, n_speeds + 3 + len(references)).

    Notes
    -----
    The states of each interval (``S = n_speeds + 3``):

    - MG1 mode and MG2 mode, each one exact state (the motor speeds follow from the vehicle speed,
      eqs. (1) and (3));
    - speed coupling at ``n_speeds`` values of ω_MG1 evenly spanning that interval's feasible range
      [lo, hi] at the delivered torque (eq. (26)'s limits, :func:`formulations.planetary.coupling_speed_bounds`):
      a per-step grid, so every grid point is feasible;
    - one more speed-coupling state: the rule-based trajectory's own ω_MG1 where the rule is in speed
      coupling, and the eq. (26) optimum (the grid split, golden-section refined for convex motors)
      elsewhere. With it the rule's whole trajectory is a path of the DP, so DP ≤ rule holds exactly, not
      only up to the grid.

    Stage energy = ``(P_el,MG1 + P_el,MG2)·dt`` at the DC bus, exactly as :func:`solvers.simulate.simulate_dual`
    computes it: the single modes are rows of a ``simulate_dual`` call with a
    :class:`~solvers.simulate.ForcedPolicy`; speed coupling uses the torques the simulator delivers and the
    split's power function (same regeneration rule, same motor losses), bit-identical to the
    ``via_simulator`` reference. Where a state cannot deliver the demand its energy is that at the torque
    the simulator delivers, and its penalty is ``shortfall_penalty`` times the missed wheel energy beyond the
    least any state of that interval misses (so where no mode can follow, the states that deliver the most
    carry no penalty). A single mode beyond its motor's maximum speed costs ``overspeed_penalty_j`` more; a
    speed-coupling state where speed coupling is infeasible is +inf.
    """
    n_d, n_t = powertrain.n_designs, demand.dt_s.size
    mg1, mg2 = powertrain.mg1, powertrain.mg2
    k, i1, i0 = powertrain.column("k"), powertrain.column("i1"), powertrain.column("i0")
    shape = (n_d, n_t)
    # 1. the torques speed coupling delivers at each interval, whatever the split. NaN speeds make the
    #    simulator's "regeneration without gain" test false, so the delivered torques are reported as is.
    probe = simulate_dual(cycle, vehicle, powertrain, strategy, battery=False, demand=demand,
                          policy=ForcedPolicy(np.full(shape, MODE_DUAL), np.full(shape, np.nan)))
    t1, t2 = probe.torque_mg1_nm, probe.torque_mg2_nm
    omega_c = demand.omega_rad_s[None, :] * i0  # carrier speed (final drive)
    lo, hi, ok = coupling_speed_bounds(k, i1, omega_c, t1, t2, mg1, mg2)
    lo, hi = np.where(ok, lo, 0.0), np.where(ok, hi, 0.0)
    # 2. speed-coupling states: n_speeds evenly over [lo, hi], plus the rule's / eq. (26)'s split point
    frac = np.linspace(0.0, 1.0, n_speeds) if n_speeds > 1 else np.array([0.5] * n_speeds)
    grid = lo[..., None] + (hi - lo)[..., None] * frac
    kk, ii1 = np.broadcast_to(k, shape), np.broadcast_to(i1, shape)
    problem = SplitProblem(mg1, mg2, kk.ravel(), ii1.ravel(), omega_c.ravel(), t1.ravel(), t2.ravel(), lo.ravel(),
                           hi.ravel(), ok.ravel())
    best = solve_split_grid(problem, n_points=strategy.split_points).omega_mg1.reshape(shape)
    best = park_idle_sun(t1, lo, hi, best)  # no torque: park the sun, as the simulator does
    extra = [np.where(np.asarray(r.mode) == MODE_DUAL, np.asarray(r.omega_mg1_rad_s, dtype=float), best)[..., None]
             for r in references]  # each policy's own split points (DP ≤ that policy exactly)
    best_rule = best if rule is None else np.where(rule.mode == MODE_DUAL, rule.omega_mg1_rad_s, best)
    w1_dual = np.where(ok[..., None], np.concatenate([grid, best_rule[..., None], *extra], axis=-1), 0.0)
    modes = state_modes(n_speeds, len(extra))
    n_s = modes.size
    dt = demand.dt_s
    if via_simulator:  # reference: every state of every design is one row of one simulate_dual call
        w1_rows = np.zeros((n_d, n_s, n_t))
        w1_rows[:, 2:, :] = np.moveaxis(w1_dual, -1, 1)
        res = _forced(cycle, vehicle, powertrain, strategy, demand, modes, w1_rows)
        w1, w2, energy, shortfall = res
    else:
        # single modes through the simulator (2 rows per design); speed coupling from the probe's torques
        # and SplitProblem.electrical_power_w, the function the simulator evaluates in speed coupling (eq. (5)
        # for ω_MG2, the motors' loss models), with the simulator's regeneration rule: braking that would
        # draw power is left to the friction brakes (P = 0). Identical to the reference path, bit for bit
        # (tests/test_dp.py); the shortfall of speed coupling does not depend on the split.
        w1, w2, energy, shortfall = _forced(cycle, vehicle, powertrain, strategy, demand, modes[:2],
                                            np.zeros((n_d, 2, n_t)))
        flat = w1_dual.reshape(n_d * n_t, n_s - 2)
        p_dual = problem.electrical_power_w(flat).reshape(n_d, n_t, n_s - 2)
        p_dual = np.where(regen_without_gain(t1[..., None], p_dual), 0.0, p_dual)  # T_MG1 has the sign of T_c
        w2_dual = problem.mg2_speed(flat).reshape(n_d, n_t, n_s - 2)
        w1 = np.concatenate([w1, w1_dual], axis=-1)
        w2 = np.concatenate([w2, w2_dual], axis=-1)
        energy = np.concatenate([energy, p_dual * dt[None, :, None]], axis=-1)
        dual_short = (probe.shortfall_w * dt)[..., None]
        shortfall = np.concatenate([shortfall, np.broadcast_to(dual_short, (n_d, n_t, n_s - 2))], axis=-1)
    # penalise only missed wheel energy beyond the least any available state of the interval misses: where
    # every state can deliver that is the whole shortfall; where none can (an interval no design can follow)
    # the states that deliver the most carry no penalty, as the simulator delivers what the limits allow
    least = np.where(np.concatenate([np.ones((n_d, n_t, 2), bool), np.broadcast_to(ok[..., None], w1_dual.shape)],
                                    axis=-1), shortfall, np.inf).min(axis=-1, keepdims=True)
    penalty = shortfall_penalty * (shortfall - least)
    penalty[..., 0] += np.where(mg1.max_torque_nm(w1[..., 0]) > 0.0, 0.0, overspeed_penalty_j)
    penalty[..., 1] += np.where(mg2.max_torque_nm(w2[..., 1]) > 0.0, 0.0, overspeed_penalty_j)
    penalty[..., 2:] = np.where(ok[..., None], penalty[..., 2:], np.inf)
    return DpStates(modes, w1, w2, energy, penalty, shortfall)


def _forced(cycle, vehicle, powertrain, strategy, demand, modes, w1_rows):
    """Simulate each design in each of ``modes`` (forced, ω_MG1 from ``w1_rows`` (n_d, n_m, T));
    returns ω1, ω2, DC-bus energy and missed wheel energy per (design, step, mode)."""
    n_d, n_m, n_t = w1_rows.shape
    mode_rows = np.broadcast_to(np.tile(modes, n_d)[:, None], (n_d * n_m, n_t))
    res = simulate_dual(cycle, vehicle, _repeat_powertrain(powertrain, n_m), strategy, battery=False,
                        demand=demand, policy=ForcedPolicy(mode_rows, w1_rows.reshape(n_d * n_m, n_t)))

    def per_state(a):  # (n_d*n_m, T) -> (n_d, T, n_m)
        return np.moveaxis(np.asarray(a).reshape(n_d, n_m, n_t), 1, -1)

    return (per_state(res.omega_mg1_rad_s), per_state(res.omega_mg2_rad_s),
            per_state((res.electrical_mg1_w + res.electrical_mg2_w) * demand.dt_s),  # motors only (no aux. load)
            per_state(res.shortfall_w * demand.dt_s))


def _recursion(states: DpStates, costs: TransitionCosts):
    """Backward recursion (loop over time only) and forward pass; returns (state path (n_d, T), J (n_d,))."""
    cost = states.stage_cost_j
    n_d, n_t, n_s = cost.shape
    w1, w2 = states.omega_mg1, states.omega_mg2
    mode_a, mode_b = states.mode[None, :, None], states.mode[None, None, :]
    rest = np.full((1, n_s), MODE_REST)
    end_e, end_p = transition_cost_j(costs, states.mode[None, :], w1[:, -1], w2[:, -1], rest, 0.0, 0.0)
    value = cost[:, -1] + end_e + end_p  # (n_d, S): cost-to-go from the last interval
    policy = np.empty((max(n_t - 1, 0), n_d, n_s), dtype=np.int32)
    for t in range(n_t - 2, -1, -1):
        e, p = transition_cost_j(costs, mode_a, w1[:, t, :, None], w2[:, t, :, None], mode_b, w1[:, t + 1, None, :],
                                 w2[:, t + 1, None, :])
        q = e + p + value[:, None, :]
        j = np.argmin(q, axis=2)
        policy[t] = j
        value = cost[:, t] + np.take_along_axis(q, j[..., None], axis=2)[..., 0]
    start_e, start_p = transition_cost_j(costs, rest, 0.0, 0.0, states.mode[None, :], w1[:, 0], w2[:, 0])
    total = value + start_e + start_p
    path = np.empty((n_d, n_t), dtype=np.int64)
    path[:, 0] = np.argmin(total, axis=1)
    rows = np.arange(n_d)
    for t in range(n_t - 1):
        path[:, t + 1] = policy[t, rows, path[:, t]]
    return path, total[rows, path[:, 0]]


@dataclass
class DpResult:
    """The DP's optimal trajectories of n designs on one cycle, and the rule-based ones' accounting.

    Energies and penalties are per design, shape (n,); trajectories have shape (n, T).

    Attributes
    ----------
    cycle : DriveCycle
        The cycle.
    designs : ndarray
        ``[k, i1, i0]`` of each design, shape (n, 3).
    n_speeds : int
        Speed-coupling grid states per interval.
    costs : TransitionCosts
        The transition costs used.
    mode : ndarray of int
        Optimal mode of each interval, (n, T).
    omega_mg1, omega_mg2 : ndarray
        Optimal motor speeds, rad/s, (n, T).
    state : ndarray of int
        Index of the optimal DP state, (n, T).
    objective_j : ndarray
        The DP's minimum (energy + penalties), J.
    stage_energy_j : ndarray
        Σ DC-bus energy of the intervals, J.
    transition_energy_j : ndarray
        Σ transition energy, J.
    penalty_j : ndarray
        Stage penalties plus drivability penalties, J.
    shifts : ndarray of int
        Number of mode changes.
    rule_stage_energy_j, rule_transition_energy_j, rule_penalty_j, rule_shifts : ndarray
        The same figures for the rule-based strategy, J (shifts: count).
    states : DpStates or None
        All states, kept when asked (tests).
    """

    cycle: DriveCycle
    designs: np.ndarray  # (n, 3)
    n_speeds: int
    costs: TransitionCosts
    mode: np.ndarray  # (n, T)
    omega_mg1: np.ndarray
    omega_mg2: np.ndarray
    state: np.ndarray
    objective_j: np.ndarray  # (n,) the DP's minimum (energy + penalties)
    stage_energy_j: np.ndarray  # (n,) Σ DC-bus energy of the intervals
    transition_energy_j: np.ndarray
    penalty_j: np.ndarray  # stage penalties + drivability penalties
    shifts: np.ndarray
    rule_stage_energy_j: np.ndarray
    rule_transition_energy_j: np.ndarray
    rule_penalty_j: np.ndarray
    rule_shifts: np.ndarray
    states: DpStates | None = None  # kept when asked (tests)

    @property
    def dc_energy_j(self) -> np.ndarray:
        """The DP's DC-bus energy (stage + transition, penalties excluded), J, (n,)."""
        return self.stage_energy_j + self.transition_energy_j

    @property
    def rule_dc_energy_j(self) -> np.ndarray:
        """The rule-based strategy's DC-bus energy (stage + transition), J, (n,)."""
        return self.rule_stage_energy_j + self.rule_transition_energy_j

    @property
    def dp_energy_kwh(self) -> np.ndarray:
        """:attr:`dc_energy_j` in kWh, (n,)."""
        return self.dc_energy_j / J_PER_KWH

    @property
    def rule_energy_kwh(self) -> np.ndarray:
        """:attr:`rule_dc_energy_j` in kWh, (n,)."""
        return self.rule_dc_energy_j / J_PER_KWH

    @property
    def control_gap_pct(self) -> np.ndarray:
        """How much energy the rule-based strategy spends above the DP optimum, % of the rule's."""
        return 100.0 * (self.rule_dc_energy_j - self.dc_energy_j) / self.rule_dc_energy_j

    def policy(self) -> ForcedPolicy:
        """The optimal control as a policy for :func:`~solvers.simulate.simulate_dual`.

        Returns
        -------
        ForcedPolicy
            The optimal modes (n, T) and, in speed coupling, ω_MG1 in rad/s (0 elsewhere).
        """
        return ForcedPolicy(self.mode.copy(), np.where(self.mode == MODE_DUAL, self.omega_mg1, 0.0))


def solve_dp(
    cycle: DriveCycle,
    vehicle: Vehicle,
    powertrain: DualMotorPowertrain,
    strategy: RuleBasedStrategy | None = None,
    n_speeds: int = DEFAULT_N_SPEEDS,
    costs: TransitionCosts | None = None,
    shortfall_penalty: float = DEFAULT_SHORTFALL_PENALTY,
    overspeed_penalty_j: float = DEFAULT_OVERSPEED_PENALTY_J,
    demand: WheelDemand | None = None,
    keep_states: bool = False,
    max_row_steps: int = MAX_ROW_STEPS,
    references=(),
) -> DpResult:
    """Find the DP-optimal mode and split of every design on a cycle.

    Parameters
    ----------
    cycle : DriveCycle
        The cycle.
    vehicle : Vehicle
        The vehicle.
    powertrain : DualMotorPowertrain
        The designs, solved in chunks (each vectorised).
    strategy : RuleBasedStrategy, optional
        The rule-based strategy to compare with (default settings if omitted).
    n_speeds : int
        Speed-coupling grid states per interval (whole number ≥ 0).
    costs : TransitionCosts, optional
        Transition costs; default :meth:`TransitionCosts.for_powertrain`.
    shortfall_penalty : float
        Cost per J of missed wheel energy, J/J (≥ 0).
    overspeed_penalty_j : float
        Cost of a single mode beyond its motor's maximum speed, J per interval (≥ 0).
    demand : WheelDemand, optional
        The cycle's wheel demand, when the caller already has it.
    keep_states : bool
        Keep all states in the result (memory-heavy; for tests).
    max_row_steps : int
        States × designs × steps per simulator call (bounds the memory).
    references : sequence
        Policies' trajectories (``mode`` and ``omega_mg1_rad_s``, (n_designs, n_steps) each) whose split points
        are added to the states (:func:`dp_states`), so that DP ≤ each of them exactly.

    Returns
    -------
    DpResult
        The optimal trajectories and the DP's and the rule's energy accounting.

    Raises
    ------
    InputError
        On a bad ``n_speeds``, negative penalties or a cycle without intervals.
    RuntimeError
        If the recovered path does not reproduce the recursion's cost (to 1e-9 relative).

    Notes
    -----
    Reported energy ("DC-bus energy") = Σ stage energy + Σ transition energy, penalties excluded. The
    optimal policy is recovered by a forward pass after the backward recursion.
    """
    if int(n_speeds) != n_speeds or n_speeds < 0:
        raise InputError(f"DP: n_speeds must be a whole number ≥ 0, got {n_speeds!r}")
    if not (shortfall_penalty >= 0 and overspeed_penalty_j >= 0):
        raise InputError("DP: penalties must be ≥ 0")
    strategy = strategy or RuleBasedStrategy()
    costs = costs or TransitionCosts.for_powertrain(powertrain)
    demand = demand or wheel_demand(cycle, vehicle)
    n_t = demand.dt_s.size
    if n_t < 1:
        raise InputError(f"DP: cycle {cycle.name} has no intervals")
    n_s = n_speeds + 3 + len(references)
    per_call = max(1, max_row_steps // (n_s * n_t))
    parts = []
    for start in range(0, powertrain.n_designs, per_call):  # chunks of designs (memory), each vectorised
        sl = slice(start, start + per_call)
        sub = DualMotorPowertrain(powertrain.mg1, powertrain.mg2, powertrain.k[sl], powertrain.i1[sl],
                                  powertrain.i0[sl])
        rule = simulate_dual(cycle, vehicle, sub, strategy, battery=False, demand=demand)
        refs = [ForcedPolicy(np.asarray(r.mode)[sl], np.asarray(r.omega_mg1_rad_s)[sl]) for r in references]
        states = dp_states(cycle, vehicle, sub, strategy, demand, n_speeds, rule, shortfall_penalty,
                           overspeed_penalty_j, references=refs)
        path, objective = _recursion(states, costs)
        parts.append(_account(states, path, objective, costs, rule, demand, keep_states, n_speeds + 2))
    cat = {key: np.concatenate([p[key] for p in parts]) for key in parts[0] if key != "states"}
    designs = np.column_stack([powertrain.k, powertrain.i1, powertrain.i0])
    states = None
    if keep_states:
        fields = ("omega_mg1", "omega_mg2", "stage_energy_j", "stage_penalty_j", "shortfall_j")
        states = DpStates(parts[0]["states"].mode,
                          *(np.concatenate([getattr(p["states"], f) for p in parts]) for f in fields))
    return DpResult(cycle=cycle, designs=designs, n_speeds=int(n_speeds), costs=costs, states=states, **cat)


def _account(states: DpStates, path, objective, costs, rule: SimulationResult, demand: WheelDemand, keep: bool,
             rule_index: int):
    take = lambda a: np.take_along_axis(a, path[..., None], axis=2)[..., 0]  # noqa: E731
    mode = states.mode[path]
    w1, w2 = take(states.omega_mg1), take(states.omega_mg2)
    stage_energy = take(states.stage_energy_j).sum(axis=1)
    stage_penalty = take(states.stage_penalty_j).sum(axis=1)
    trans_e, trans_p, shifts = trajectory_transitions(costs, mode, w1, w2)
    recomputed = stage_energy + stage_penalty + trans_e + trans_p
    scale = np.maximum(np.abs(objective), 1.0)
    if not np.all(np.abs(recomputed - objective) <= _RECURSION_CHECK_REL * scale):
        raise RuntimeError(f"DP: path cost {recomputed} does not reproduce the recursion's {objective}")
    rule_e, rule_p, rule_shifts = trajectory_transitions(costs, rule.mode, rule.omega_mg1_rad_s, rule.omega_mg2_rad_s)
    rule_state = np.where(rule.mode == MODE_DUAL, rule_index, rule.mode)  # the rule's path on the DP grid
    rule_penalty = np.take_along_axis(states.stage_penalty_j, rule_state[..., None], axis=2)[..., 0].sum(axis=1)
    return {
        "mode": mode, "omega_mg1": w1, "omega_mg2": w2, "state": path, "objective_j": objective,
        "stage_energy_j": stage_energy, "transition_energy_j": trans_e, "penalty_j": stage_penalty + trans_p,
        "shifts": shifts,
        "rule_stage_energy_j": ((rule.electrical_mg1_w + rule.electrical_mg2_w) * demand.dt_s).sum(axis=1),
        "rule_transition_energy_j": rule_e, "rule_penalty_j": rule_penalty + rule_p, "rule_shifts": rule_shifts,
        "states": states if keep else None,
    }


def resimulate(dp: DpResult, vehicle: Vehicle, powertrain: DualMotorPowertrain, strategy: RuleBasedStrategy,
               battery=True, soc_init: float = 0.9, demand: WheelDemand | None = None):
    """Re-simulate the DP's optimal policy, with the battery by default.

    Parameters
    ----------
    dp : DpResult
        The DP's solution.
    vehicle : Vehicle
        The vehicle.
    powertrain : DualMotorPowertrain
        The designs the DP was solved for.
    strategy : RuleBasedStrategy
        Regeneration rule and split settings of the simulator.
    battery : bool or BatteryPack
        As in :func:`~solvers.simulate.simulate_dual`: ``True`` for the paper's pack, ``False`` for none.
    soc_init : float
        Initial state of charge, 0–1.
    demand : WheelDemand, optional
        The cycle's wheel demand, when the caller already has it.

    Returns
    -------
    result : SimulationResult
        The re-simulation.
    dc_energy_j : ndarray
        The motors' DC-bus energy of the re-simulation (the simulator's terminal energy without the vehicle's
        auxiliary load, which is the same for every policy and left out of the DP's energies) plus the
        transition energy of the re-simulated trajectory, J, (n,).
    """
    res = simulate_dual(dp.cycle, vehicle, powertrain, strategy, battery=battery, soc_init=soc_init,
                        policy=dp.policy(), demand=demand)
    trans_e, _, _ = trajectory_transitions(dp.costs, res.mode, res.omega_mg1_rad_s, res.omega_mg2_rad_s)
    return res, ((res.electrical_mg1_w + res.electrical_mg2_w) * res.dt_s).sum(axis=1) + trans_e


def evaluate_dp(
    cycle: DriveCycle,
    vehicle: Vehicle,
    powertrain: DualMotorPowertrain,
    strategy: RuleBasedStrategy | None = None,
    soc_init: float = 0.9,
    n_speeds: int = DEFAULT_N_SPEEDS,
    costs: TransitionCosts | None = None,
    battery=True,
) -> dict:
    """The DP-optimal control of one design, re-simulated with the battery (``studies.evaluate --strategy dp``).

    Parameters
    ----------
    cycle : DriveCycle
        The cycle.
    vehicle : Vehicle
        The vehicle.
    powertrain : DualMotorPowertrain
        Exactly one design.
    strategy : RuleBasedStrategy, optional
        The rule-based strategy to compare with (default settings if omitted).
    soc_init : float
        Initial state of charge, 0–1.
    n_speeds : int
        Speed-coupling grid states per interval.
    costs : TransitionCosts, optional
        Transition costs; default :meth:`TransitionCosts.for_powertrain`.
    battery : bool or BatteryPack
        Battery of the re-simulations (``True``: the paper's pack).

    Returns
    -------
    dict
        The ``studies.evaluate --json`` keys of the re-simulation (:meth:`SimulationResult.summary`) plus
        ``dp_energy_kwh`` and ``rule_energy_kwh`` (DC-bus energy incl. transitions, kWh), ``control_gap_pct``
        (%), ``shifts``, ``rule_shifts``, ``dp_transition_kwh``, ``rule_transition_kwh``, ``dp_penalty_kwh``,
        ``rule_soc_energy_kwh``, ``resim_rel_error``, ``n_speeds`` and ``transition_costs``.

    Raises
    ------
    InputError
        If ``powertrain`` holds more than one design.
    RuntimeError
        If the re-simulated DC-bus energy differs from the DP's by more than 1e-9 relative.
    """
    if powertrain.n_designs != 1:
        raise InputError(f"evaluate_dp: one design at a time, got {powertrain.n_designs}")
    strategy = strategy or RuleBasedStrategy()
    demand = wheel_demand(cycle, vehicle)
    dp = solve_dp(cycle, vehicle, powertrain, strategy, n_speeds, costs, demand=demand)
    res, resim_j = resimulate(dp, vehicle, powertrain, strategy, battery=battery, soc_init=soc_init, demand=demand)
    rel = float(abs(resim_j[0] - dp.dc_energy_j[0]) / max(abs(dp.dc_energy_j[0]), 1.0))
    if rel > _RECURSION_CHECK_REL:
        raise RuntimeError(f"DP: re-simulated policy gives {resim_j[0]:.6f} J, the DP {dp.dc_energy_j[0]:.6f} J")
    rule_soc = simulate_dual(cycle, vehicle, powertrain, strategy, battery=battery, soc_init=soc_init, demand=demand)
    out = res.summary()
    out.update({
        "strategy": "dp",
        "dp_energy_kwh": float(dp.dp_energy_kwh[0]),
        "rule_energy_kwh": float(dp.rule_energy_kwh[0]),
        "control_gap_pct": float(dp.control_gap_pct[0]),
        "shifts": int(dp.shifts[0]),
        "rule_shifts": int(dp.rule_shifts[0]),
        "dp_transition_kwh": float(dp.transition_energy_j[0] / J_PER_KWH),
        "rule_transition_kwh": float(dp.rule_transition_energy_j[0] / J_PER_KWH),
        "dp_penalty_kwh": float(dp.penalty_j[0] / J_PER_KWH),
        "rule_soc_energy_kwh": float(rule_soc.energies_kwh()[0]),
        "resim_rel_error": rel,
        "n_speeds": int(n_speeds),
        "transition_costs": asdict(dp.costs),
    })
    return out


