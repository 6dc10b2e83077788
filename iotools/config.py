"""Configuration: TOML files for the vehicle, motors, battery, strategy, design and study.

The paper's set-up ships as ``data/configs/*.toml``; a user's files (``--config FILE``, repeatable)
override it key by key, and ``--set section.key=value`` overrides those. Every key is checked
against one schema: unknown keys, wrong types, missing required keys and out-of-range values are
errors that name the file, the key and the allowed range. Built objects (``Vehicle``,
``MotorSpec``, ``BatteryPack``, ``RuleBasedStrategy`` settings, the design) come from here, so a
study or CLI never restates a default.
"""

from __future__ import annotations

import copy
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from formulations.battery import CELLS, BatteryPack, load_cell
from formulations.design import K_BOUNDS, PlanetaryDesign
from formulations.errors import InputError
from formulations.motor import DEFAULT_MOTOR_MODEL, MOTOR_MODELS, MotorSpec, make_motor
from formulations.strategy import SPLIT_METHODS, RuleBasedStrategy
from formulations.units import W_PER_KW
from formulations.vehicle import Vehicle
from iotools.paths import DATA_DIR

CONFIG_DIR = DATA_DIR / "configs"
DEFAULT_FILES = ("vehicle.toml", "motors.toml", "battery.toml", "strategy.toml", "study.toml")
INF = math.inf


@dataclass(frozen=True)
class Key:
    """Schema of one key: type, allowed range for numbers (``lo ≤ v ≤ hi``, or ``lo < v ≤ hi`` with
    ``open_lo``), allowed choices (strings) and what a non-number should be, for messages."""

    kind: type | tuple[type, ...]
    lo: float = -INF
    hi: float = INF
    open_lo: bool = False
    choices: tuple[str, ...] = ()
    what: str = ""

    def describe(self) -> str:
        if self.choices:
            return "one of " + ", ".join(self.choices)
        if self.kind in (float, int):
            left = "(" if self.open_lo else "["
            right = ")" if self.hi == INF else "]"
            noun = "an integer" if self.kind is int else "a number"

            def fmt(x: float) -> str:
                return str(int(x)) if self.kind is int and math.isfinite(x) else f"{x:g}"

            return f"{noun} in {left}{fmt(self.lo)}, {fmt(self.hi)}{right}"
        if self.kind is bool:
            return "true or false"
        return self.what or getattr(self.kind, "__name__", str(self.kind))


def _pos(what: str = "") -> Key:
    return Key(float, 0.0, INF, open_lo=True, what=what)


_MOTOR_MODEL_CHOICES = (DEFAULT_MOTOR_MODEL, *(m for m in MOTOR_MODELS if m != DEFAULT_MOTOR_MODEL))
_MOTOR = {
    "rated_power_kw": _pos(), "peak_power_kw": _pos(), "rated_torque_nm": _pos(), "max_torque_nm": _pos(),
    "rated_speed_rpm": _pos(), "max_speed_rpm": _pos(), "rotor_inertia_kg_m2": Key(float, 0.0, 10.0),
}
SCHEMA: dict[str, dict[str, Key]] = {
    "vehicle": {
        "mass_kg": _pos(), "frontal_area_m2": _pos(), "drag_coefficient": Key(float, 0.0, 2.0, True),
        "rolling_coefficient": Key(float, 0.0, 0.1), "wheel_radius_m": Key(float, 0.0, 2.0, True),
        "transmission_efficiency": Key(float, 0.0, 1.0, True), "rotating_mass_factor": Key(float, 1.0, 2.0),
        "max_speed_kmh": Key(float, 0.0, 400.0, True), "accel_targets": Key(list, what="a list of [km/h, s] pairs"),
        "max_grade_pct": Key(float, 0.0, 100.0), "grade_speed_kmh": Key(float, 0.0, 200.0, True),
        "cruise_speed_kmh": Key(float, 0.0, 300.0, True), "cruise_range_km": _pos(),
        "driven_axle_load_share": Key(float, 0.0, 1.0, True), "adhesion_coefficient": Key(float, 0.0, 2.0, True),
        "auxiliary_power_kw": Key(float, 0.0, 50.0),
    },
    "motors": {"model": Key(str, choices=_MOTOR_MODEL_CHOICES)},
    "motors.mg1": _MOTOR, "motors.mg2": _MOTOR, "motors.baseline": _MOTOR,
    "battery": {
        "cell": Key(str, choices=tuple(CELLS)), "n_series": Key(int, 1, 1000),
        "capacity_ah": _pos(), "nominal_voltage_v": _pos(), "soc_init": Key(float, 0.0, 1.0, True),
    },
    "strategy": {
        "mg1_max_speed_kmh": _pos(), "mg2_max_speed_kmh": _pos(), "hysteresis_kmh": Key(float, 0.0, 50.0),
        "regen": Key(bool), "split": Key(str, choices=SPLIT_METHODS), "split_points": Key(int, 2, 10001),
    },
    "design": {"k": Key(float, *K_BOUNDS), "i1": _pos(), "i0": _pos(), "single_i0": _pos()},
    "study": {
        "objective_cycles": Key(list, what="a list of cycle names or CSV paths"),
        "pso_population": Key(int, 2, 100000), "pso_iterations": Key(int, 1, 100000),
        "grid_step": Key(float, 0.0, 1.0, True), "dp_speeds": Key(int, 3, 2001), "seed": Key(int, 0, 2**32 - 1),
    },
}


def _flatten(data: dict, source: str, prefix: str = "") -> dict[str, dict[str, tuple[Any, str]]]:
    """{section: {key: (value, source)}} with nested tables as dotted sections."""
    out: dict[str, dict[str, tuple[Any, str]]] = {}
    for key, value in data.items():
        name = f"{prefix}.{key}" if prefix else key
        if isinstance(value, dict):
            if name not in SCHEMA and not any(s.startswith(name + ".") for s in SCHEMA):
                raise InputError(f"{source}: unknown section [{name}]; known: {', '.join(sorted(SCHEMA))}")
            for sec, items in _flatten(value, source, name).items():
                out.setdefault(sec, {}).update(items)
        else:
            if not prefix:
                raise InputError(f"{source}: key {key!r} must be inside a section such as [vehicle]")
            out.setdefault(prefix, {})[key] = (value, source)
    return out


def _check(section: str, key: str, value: Any, source: str) -> Any:
    schema = SCHEMA.get(section)
    if schema is None:
        raise InputError(f"{source}: unknown section [{section}]; known: {', '.join(sorted(SCHEMA))}")
    spec = schema.get(key)
    if spec is None:
        raise InputError(f"{source}: [{section}] unknown key {key!r}; known: {', '.join(sorted(schema))}")
    where = f"{source}: [{section}] {key}"
    if spec.kind is float and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)
    if spec.kind is bool and not isinstance(value, bool) or (
        spec.kind is not bool and isinstance(value, bool)
    ) or not isinstance(value, spec.kind):
        raise InputError(f"{where}: must be {spec.describe()}, got {value!r}")
    if spec.choices and value not in spec.choices:
        raise InputError(f"{where}: must be {spec.describe()}, got {value!r}")
    if spec.kind in (float, int):
        low_ok = value > spec.lo if spec.open_lo else value >= spec.lo
        if not (math.isfinite(value) and low_ok and value <= spec.hi):
            raise InputError(f"{where}: must be {spec.describe()}, got {value!r}")
    if key == "accel_targets" and not (value and all(
        isinstance(p, list) and len(p) == 2
        and all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) and x > 0 for x in p)
        for p in value
    )):
        raise InputError(f"{where}: must be a list of [speed_kmh, time_s] pairs of positive numbers, got {value!r}")
    if key == "objective_cycles" and not (value and all(isinstance(x, str) and x for x in value)):
        raise InputError(f"{where}: must be a non-empty list of cycle names or CSV paths, got {value!r}")
    return value


def read_toml(path: Path) -> dict:
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: config file not found")
    try:
        with path.open("rb") as fh:
            return tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: not valid TOML ({exc})") from None
    except UnicodeDecodeError:
        raise InputError(f"{path}: not a UTF-8 text file") from None


@dataclass(frozen=True)
class Config:
    """Validated settings: ``values[section][key]`` and where each came from."""

    values: dict[str, dict[str, Any]]
    sources: dict[str, dict[str, str]]

    def section(self, name: str) -> dict[str, Any]:
        return dict(self.values.get(name, {}))

    def get(self, section: str, key: str) -> Any:
        return self.values[section][key]


def load_config(files: list[str | Path] | tuple = (), overrides: list[str] | tuple = ()) -> Config:
    """Defaults (data/configs) <- user ``files`` in order <- ``overrides`` ("section.key=value", TOML
    values). Raises :class:`InputError` naming the file and key on any problem."""
    merged: dict[str, dict[str, tuple[Any, str]]] = {}
    for path in [CONFIG_DIR / f for f in DEFAULT_FILES] + [Path(f) for f in files]:
        for section, items in _flatten(read_toml(path), str(path)).items():
            merged.setdefault(section, {}).update(items)
    for text in overrides:
        name, sep, raw = text.partition("=")
        section, dot, key = name.strip().rpartition(".")
        if not sep or not dot:
            raise InputError(f"--set {text!r}: expected section.key=value, e.g. --set vehicle.mass_kg=1600")
        try:
            value = tomllib.loads(f"v = {raw.strip()}")["v"]
        except tomllib.TOMLDecodeError:
            value = raw.strip()  # a bare string such as param-pm25
        merged.setdefault(section, {})[key] = (value, f"--set {name.strip()}")
    values: dict[str, dict[str, Any]] = {}
    sources: dict[str, dict[str, str]] = {}
    for section, items in merged.items():
        for key, (value, source) in items.items():
            values.setdefault(section, {})[key] = _check(section, key, copy.deepcopy(value), source)
            sources.setdefault(section, {})[key] = source
    for section, schema in SCHEMA.items():
        missing = [k for k in schema if k not in values.get(section, {})]
        if missing:
            raise InputError(f"config: [{section}] is missing required key(s) {', '.join(missing)}")
    return Config(values, sources)


# ----------------------------------------------------------------------------- builders
def build_vehicle(cfg: Config) -> Vehicle:
    v = cfg.section("vehicle")
    v["accel_targets"] = tuple(tuple(float(x) for x in pair) for pair in v["accel_targets"])
    v["auxiliary_power_w"] = v.pop("auxiliary_power_kw") * W_PER_KW
    return _built(lambda: Vehicle(**v), cfg, "vehicle")


def build_motor_spec(cfg: Config, which: str) -> MotorSpec:
    """``which`` in mg1, mg2, baseline."""
    m = cfg.section(f"motors.{which}")
    label = {"mg1": "MG1", "mg2": "MG2", "baseline": "baseline"}[which]
    return _built(
        lambda: MotorSpec(
            label, m["rated_power_kw"] * W_PER_KW, m["peak_power_kw"] * W_PER_KW, m["rated_torque_nm"],
            m["max_torque_nm"], m["rated_speed_rpm"], m["max_speed_rpm"], m["rotor_inertia_kg_m2"],
        ),
        cfg, f"motors.{which}",
    )


def build_motor(cfg: Config, which: str):
    return make_motor(build_motor_spec(cfg, which), cfg.get("motors", "model"))


def build_battery(cfg: Config) -> BatteryPack:
    b = cfg.section("battery")
    return _built(
        lambda: BatteryPack(load_cell(b["cell"]), b["n_series"], b["capacity_ah"], b["nominal_voltage_v"]),
        cfg, "battery",
    )


def build_strategy(cfg: Config):
    return _built(lambda: RuleBasedStrategy(**cfg.section("strategy")), cfg, "strategy")


def build_design(cfg: Config) -> PlanetaryDesign:
    d = cfg.section("design")
    return _built(lambda: PlanetaryDesign(d["k"], d["i1"], d["i0"]), cfg, "design")


def _built(make, cfg: Config, section: str):
    """Build an object; a consistency error (e.g. peak < rated) names the files of the section."""
    try:
        return make()
    except InputError as exc:
        files = sorted(set(cfg.sources.get(section, {}).values()))
        raise InputError(f"{', '.join(files)}: [{section}] {exc}") from None
