"""The transmission-design objective of section 3.3.2, eqs. (16)–(18), for a batch of designs.

Variables (eq. (16)): ``X = [k, i1, i0]``, one design per row of an (n, 3) array. Objective (eq. (17)):
the energy the motors draw over several cycles, ``Q = ∫ ΔP/η_motor dt`` with ΔP the road-load
power of eq. (18) — here the backward simulation of :func:`solvers.simulate.simulate_dual` under
the rule-based strategy with the optimal split (the road load, the mode kinematics, the motor
losses and the transmission efficiency all come from there). Constraints: (19)-(21) from
:func:`formulations.transmission.constraint_values` and a trace-miss constraint (a design that
cannot deliver the cycle is infeasible, not cheap — DESIGN §2), all as ``g ≤ 0``.

Trace misses: a design misses the trace at an interval where it delivers less wheel power than asked
(:meth:`solvers.simulate.SimulationResult.trace_miss_mask`, the steps ``summary()["trace_miss"]``
counts). Intervals that no car of this class can follow are excused from the constraint (they are
counted and reported, never hidden): a wheel force above the adhesion limit ``F_Z·φ`` of constraint
(20), or a wheel power above the two motors' combined peak power through η_t. The real-road stand-ins
contain a few such intervals (Zibo_urban: 3 intervals at up to 3.8 m/s², i.e. 7.2 kN against 6.4 kN of
adhesion), which would otherwise make every design infeasible.

Energy measure (``measure``):

* ``"terminal"`` (default): the DC-bus energy ``∫ (P_el,MG1 + P_el,MG2) dt`` summed over the cycles
  (= the battery terminal energy; the battery model is skipped). This is eq. (17) as written — the
  motors' electrical energy, which contains the motor and transmission efficiencies and nothing
  else — and it halves the cost of an evaluation (the SOC fixed point is about as expensive as the
  rest of the simulation on long cycles).
* ``"soc"``: the paper's reporting figure ΔSOC × nominal pack energy (battery included). It adds the
  pack's I²R loss and the OCV/U_nom factor, both increasing functions of the terminal energy on a
  given cycle, so the ranking of designs is the same to within the battery's small nonlinearity
  (tests/test_pso.py checks the rank correlation on random feasible designs).

Cycles: the paper uses China_CITY, Zibo_suburban and UDDS. China_CITY is not public (data/cycles/
README.md); as in the shipped study configuration (data/configs/study.toml) its stand-in is the
real-road urban stand-in ``Zibo_urban`` of :mod:`iotools.real_road` (14.5 km/h; the paper's
design targets Chinese city driving), and ``Zibo_suburban`` is that module's suburban stand-in.
Any list of cycle names or
DriveCycle objects can be given instead.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np

from formulations.battery import BatteryPack
from formulations.cycle import DriveCycle
from formulations.demand import WheelDemand, wheel_demand
from formulations.design import K_BOUNDS
from formulations.errors import InputError
from formulations.motor import MG1_SPEC, MG2_SPEC, MotorModel, make_motor
from formulations.planetary import DualMotorPowertrain
from formulations.strategy import RuleBasedStrategy
from formulations.transmission import adhesion_force_n, constraint_values
from formulations.units import J_PER_KWH
from formulations.vehicle import Vehicle
from iotools.cycles import load_cycle
from solvers.simulate import simulate_dual

PAPER_OBJECTIVE_CYCLES = ("China_CITY", "Zibo_suburban", "UDDS")  # section 3.3.2 (2)
CYCLE_STAND_INS = {"China_CITY": "Zibo_urban"}  # not public (data/configs/study.toml does the same)
MEASURES = ("terminal", "soc")
CONSTRAINT_NAMES = ("g19_grade", "g20_adhesion", "g21_top_speed", "g_trace_miss_kwh")
_DEFAULT_MAX_DESIGN_STEPS = 400_000  # designs x steps per simulate_dual call (bounds the memory)


def resolve_cycle_name(name: str) -> str:
    """The cycle actually loaded for a paper cycle name.

    Parameters
    ----------
    name : str
        A cycle name as the paper writes it (e.g. ``China_CITY``).

    Returns
    -------
    str
        The name to load: ``China_CITY`` -> ``Zibo_urban`` (its real-road stand-in), others unchanged.
    """
    return CYCLE_STAND_INS.get(name, name)


def unavoidable_miss(demand: WheelDemand, vehicle: Vehicle, mg1=MG1_SPEC, mg2=MG2_SPEC) -> np.ndarray:
    """Intervals no design of the class can follow (n_steps,): wheel force above the adhesion limit
    of (20), or wheel power above (P_peak,MG1 + P_peak,MG2)·η_t."""
    force_n = demand.torque_nm / vehicle.wheel_radius_m
    peak_w = (mg1.peak_power_w + mg2.peak_power_w) * vehicle.transmission_efficiency
    return (force_n > adhesion_force_n(vehicle)) | (demand.power_w > peak_w)


def objective_cycles(cycles: Iterable[str | DriveCycle] | None = None) -> tuple[DriveCycle, ...]:
    """The cycles of the objective (default: the paper's three, with stand-ins), loaded."""
    items = PAPER_OBJECTIVE_CYCLES if cycles is None else tuple(cycles)
    if not items:
        raise InputError("objective: give at least one cycle")
    return tuple(c if isinstance(c, DriveCycle) else load_cycle(resolve_cycle_name(str(c))) for c in items)


def as_designs(designs) -> np.ndarray:
    """An (n, 3) float array of (k, i1, i0); raises InputError on a bad shape or non-finite values."""
    x = np.asarray(designs, dtype=float)
    if x.ndim == 1:
        x = x[None, :]
    if x.ndim != 2 or x.shape[1] != 3:
        raise InputError(f"designs must be an (n, 3) array of (k, i1, i0), got shape {np.shape(designs)}")
    if not np.all(np.isfinite(x)):
        raise InputError("designs must be finite")
    return x


@dataclass(frozen=True)
class ObjectiveValues:
    """Objective and constraints of a batch of n designs.

    ``energy_kwh`` (n,) is the total over the cycles (+inf where (19)-(21) or the k bounds fail:
    such designs are not simulated); ``per_cycle_kwh`` (n, n_cycles); ``constraints`` (n, 4) are
    ``g ≤ 0`` values in the order of :data:`CONSTRAINT_NAMES` (the last is the missed wheel energy
    summed over the cycles, kWh); ``feasible`` = all ``g ≤ 0`` and the energy is finite."""

    designs: np.ndarray
    energy_kwh: np.ndarray
    per_cycle_kwh: np.ndarray
    constraints: np.ndarray
    miss_steps: np.ndarray  # (n, n_cycles) steps with a trace miss (excused ones included)
    excused_steps: np.ndarray  # (n_cycles,) steps no design can follow (not counted in the constraint)
    simulated: np.ndarray  # (n,) bool
    feasible: np.ndarray  # (n,) bool


@dataclass
class DesignObjective:
    """Eqs. (16)-(18) over ``cycles`` for batches of designs (the PSO's and the grid's objective).

    One ``simulate_dual`` call per cycle for the whole batch (chunked so that a call holds at most
    ``max_design_steps`` design-steps); designs that violate (19)-(21) are not simulated.
    """

    cycles: Sequence[DriveCycle] = field(default_factory=objective_cycles)
    vehicle: Vehicle = field(default_factory=Vehicle)
    mg1: MotorModel | None = None
    mg2: MotorModel | None = None
    strategy: RuleBasedStrategy = field(default_factory=RuleBasedStrategy)
    measure: str = "terminal"
    soc_init: float = 0.9
    battery: BatteryPack | None = None  # the pack of measure "soc" (default: the paper's)
    max_design_steps: int = _DEFAULT_MAX_DESIGN_STEPS
    n_evaluations: int = 0  # designs evaluated so far (simulated or not)

    def __post_init__(self) -> None:
        if self.measure not in MEASURES:
            raise InputError(f"objective: measure must be one of {', '.join(MEASURES)}, got {self.measure!r}")
        if self.max_design_steps < 1:
            raise InputError("objective: max_design_steps must be ≥ 1")
        self.cycles = tuple(self.cycles)
        if not self.cycles:
            raise InputError("objective: give at least one cycle")
        self.mg1 = self.mg1 or make_motor(MG1_SPEC)
        self.mg2 = self.mg2 or make_motor(MG2_SPEC)
        self._demands: tuple[WheelDemand, ...] = tuple(wheel_demand(c, self.vehicle) for c in self.cycles)
        self._excused = tuple(unavoidable_miss(d, self.vehicle, self.mg1.spec, self.mg2.spec) for d in self._demands)

    @property
    def excused_steps(self) -> np.ndarray:
        """Per cycle, the number of intervals no design can follow (excused from the constraint)."""
        return np.array([int(e.sum()) for e in self._excused])

    @property
    def cycle_names(self) -> list[str]:
        return [c.name for c in self.cycles]

    @property
    def n_steps(self) -> int:
        return int(sum(d.dt_s.size for d in self._demands))

    def design_constraints(self, designs) -> np.ndarray:
        """(19)-(21) as ``g ≤ 0``, (n, 3); the k bounds are the search box's, checked separately."""
        x = as_designs(designs)
        return constraint_values(x[:, 0], x[:, 1], x[:, 2], self.vehicle, self.mg1.spec, self.mg2.spec)

    def evaluate(self, designs, tol: float = 1e-12) -> ObjectiveValues:
        """Energy and constraints of every design in ``designs`` (n, 3)."""
        x = as_designs(designs)
        n, n_c = x.shape[0], len(self.cycles)
        g = np.zeros((n, 4))
        g[:, :3] = self.design_constraints(x)
        in_box = (x[:, 0] >= K_BOUNDS[0]) & (x[:, 0] <= K_BOUNDS[1]) & (x[:, 1] > 0) & (x[:, 2] > 0)
        run = in_box & np.all(g[:, :3] <= tol, axis=1)
        per_cycle = np.full((n, n_c), np.inf)
        missed_kwh = np.zeros((n, n_c))
        miss_steps = np.zeros((n, n_c), dtype=int)
        idx = np.flatnonzero(run)
        for c, (cycle, demand, excused) in enumerate(zip(self.cycles, self._demands, self._excused, strict=True)):
            rows = max(1, self.max_design_steps // max(1, demand.dt_s.size))
            for start in range(0, idx.size, rows):  # chunks of designs, each one vectorised call
                sel = idx[start:start + rows]
                e, m_kwh, m_steps = self._simulate(cycle, demand, excused, x[sel])
                per_cycle[sel, c], missed_kwh[sel, c], miss_steps[sel, c] = e, m_kwh, m_steps
        g[:, 3] = missed_kwh.sum(axis=1)
        energy = per_cycle.sum(axis=1)
        feasible = run & (g[:, 3] <= 0.0) & np.isfinite(energy)
        self.n_evaluations += n
        return ObjectiveValues(x, energy, per_cycle, g, miss_steps, self.excused_steps, run, feasible)

    def _simulate(self, cycle: DriveCycle, demand: WheelDemand, excused: np.ndarray, x: np.ndarray):
        powertrain = DualMotorPowertrain(self.mg1, self.mg2, x[:, 0], x[:, 1], x[:, 2])
        battery = (self.battery or True) if self.measure == "soc" else False
        result = simulate_dual(cycle, self.vehicle, powertrain, self.strategy, battery=battery,
                               soc_init=self.soc_init, demand=demand)
        miss = result.trace_miss_mask()  # the steps summary()["trace_miss"] counts
        counted = miss & ~excused[None, :]
        missed_kwh = (np.where(counted, result.shortfall_w, 0.0) * result.dt_s).sum(axis=1) / J_PER_KWH
        return result.energies_kwh(), missed_kwh, miss.sum(axis=1)


