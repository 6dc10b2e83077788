"""The design objective of eqs. (16)–(18) evaluated under an implementable policy instead of the rule
(co-design: the PSO of (k, i1, i0) with the controller it will run)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from formulations.cycle import DriveCycle
from formulations.demand import WheelDemand
from formulations.errors import InputError
from formulations.planetary import DualMotorPowertrain
from formulations.policies import (
    InstantPolicy,
)
from formulations.units import J_PER_KWH
from solvers.dp_costs import TransitionCosts, trajectory_transitions
from solvers.objective import DesignObjective
from solvers.policies import instant_states, mode_table, path_costs
from solvers.simulate import simulate_dual


@dataclass
class PolicyObjective(DesignObjective):
    """The PSO objective (eqs. (16)–(21)) with the ``rule`` or the ``instant`` policy, charged the transition costs.

    Energy = the motors' DC-bus energy under the policy *including* the DP's transition costs, summed over the
    cycles, kWh (the rule-based :class:`~solvers.objective.DesignObjective` has no transition costs; the auxiliary
    load, the same for every design and policy, is left out); constraints as there (the trace-miss constraint from
    the policy's own shortfall). Only ``measure="terminal"``. The ``rule-tuned`` policy, whose thresholds must be
    re-optimised with the design, has its own objective over (design, thresholds):
    :class:`solvers.codesign.CodesignObjective`.

    Attributes
    ----------
    policy : str
        ``rule`` or ``instant``.
    instant : InstantPolicy
        Parameters of ``instant``.
    """

    policy: str = "instant"
    instant: InstantPolicy = field(default_factory=InstantPolicy)

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.policy not in ("rule", "instant"):
            raise InputError(f"policy objective: policy must be rule or instant, got {self.policy!r} (rule-tuned: "
                             "solvers.codesign.CodesignObjective)")
        if self.measure != "terminal":
            raise InputError("policy objective: only measure='terminal' (DC-bus energy incl. transitions)")

    def _simulate(self, cycle: DriveCycle, demand: WheelDemand, excused: np.ndarray, x: np.ndarray):
        powertrain = DualMotorPowertrain(self.mg1, self.mg2, x[:, 0], x[:, 1], x[:, 2])
        costs = TransitionCosts.for_powertrain(powertrain)
        if self.policy == "rule":
            res = simulate_dual(cycle, self.vehicle, powertrain, self.strategy, battery=None, demand=demand,
                                auxiliary_power_w=0.0)
            trans, _, _ = trajectory_transitions(costs, res.mode, res.omega_mg1_rad_s, res.omega_mg2_rad_s)
            energy_j = (res.battery_power_w * res.dt_s).sum(axis=1) + trans
            miss, shortfall = res.trace_miss_mask(), res.shortfall_w
        else:
            table = mode_table(cycle, self.vehicle, powertrain, self.strategy, demand)
            pc = path_costs(table, instant_states(table, costs, self.instant), costs)
            energy_j, shortfall = pc.dc_energy_j, pc.shortfall_w
            miss = shortfall > table.miss_threshold_w
        g = self.trace_constraint(cycle, powertrain, miss, shortfall, excused)
        return energy_j / J_PER_KWH + self.catch_up_kwh(cycle, shortfall), g, miss.sum(axis=1)
