"""Drive cycles: loading and validating ``time_s,speed_kmh`` CSV files, per-interval kinematics,
and the statistics of Tables 3-4.

Kinematics follow the interval scheme of DESIGN §2: for samples v_k, v_{k+1} over dt the interval
uses v̄ = (v_k + v_{k+1})/2 and a = (v_{k+1} − v_k)/dt, which conserves kinetic energy exactly.

Statistics convention (reproduces the paper's Table 3, see data/cycles/README.md): a band share is
the share of 1 Hz *samples* with lo ≤ v < hi, standstill included; average speed is
distance/duration with stops included; power statistics use eq. (18) at the samples (see :func:`demand_power_w`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from formulations.data_paths import CYCLES_DIR
from formulations.errors import InputError
from formulations.units import W_PER_KW, grade_pct_to_rad, kmh_to_ms, ms_to_kmh
from formulations.vehicle import Vehicle, road_load_force_n

MAX_SPEED_KMH = 250.0
MAX_ACCEL_MS2 = 10.0
REQUIRED_COLUMNS = ("time_s", "speed_kmh")
OPTIONAL_COLUMNS = ("grade_pct",)
LOG_SUFFIXES = (".csv", ".gpx", ".json")  # a name with one of these suffixes is a file, never a cycle name

# Paper names -> shipped files (data/cycles). WLTC is the variant that reproduces the paper.
SHIPPED_CYCLES = {
    "NEDC": "nedc.csv",
    "UDDS": "udds.csv",
    "WLTC": "wltc_class3_carculator.csv",
    "WLTC_3b": "wltc_class3.csv",
    "WLTC_3a": "wltc_class3a.csv",
    "ECE": "ece.csv",
    "ECE_R83": "ece_r83.csv",
    "EUDC": "eudc.csv",
    "EUDC_LOW": "eudc_low.csv",
    "WVUCITY": "wvucity.csv",
    "WVUINTER": "wvuinter.csv",
    "WVUSUB": "wvusub.csv",
    "INDIA_HWY_SAMPLE": "india_hwy_sample.csv",
    "INDIA_URBAN_SAMPLE": "india_urban_sample.csv",
    "FTP75": "ftp75.csv",
    "HWFET": "hwfet.csv",
    "US06": "us06.csv",
    "NYCC": "nycc.csv",
    "LA92": "la92.csv",
    "JAPAN_1015": "japan_1015.csv",
    "ARTEMIS_URBAN": "artemis_urban.csv",
    "ARTEMIS_RURAL": "artemis_rural.csv",
    "ARTEMIS_MOTORWAY130": "artemis_motorway130.csv",
    "ARTEMIS_MOTORWAY150": "artemis_motorway150.csv",
}


@dataclass(frozen=True)
class DriveCycle:
    """A speed trace sampled at ``time_s`` (s, strictly increasing, starting anywhere).

    Per-interval arrays have ``n_samples - 1`` entries.
    """

    name: str
    time_s: np.ndarray
    speed_kmh: np.ndarray
    grade_pct: np.ndarray | None = None  # per sample; None = level road
    source: str = ""
    meta: dict = field(default_factory=dict, compare=False)

    def __post_init__(self) -> None:
        for attr in ("time_s", "speed_kmh") + (("grade_pct",) if self.grade_pct is not None else ()):
            arr = np.ascontiguousarray(getattr(self, attr), dtype=float)
            arr.setflags(write=False)
            object.__setattr__(self, attr, arr)
        if self.time_s.shape != self.speed_kmh.shape or self.time_s.ndim != 1 or self.time_s.size < 2:
            raise InputError(f"cycle {self.name!r}: needs at least two samples of time and speed")
        if self.grade_pct is not None and self.grade_pct.shape != self.time_s.shape:
            raise InputError(f"cycle {self.name!r}: grade_pct must have one value per sample")

    # --- per-interval kinematics (DESIGN §2) ---
    @property
    def n_samples(self) -> int:
        return int(self.time_s.size)

    @property
    def n_steps(self) -> int:
        """Number of intervals."""
        return self.n_samples - 1

    @property
    def dt_s(self) -> np.ndarray:
        return np.diff(self.time_s)

    @property
    def speed_ms(self) -> np.ndarray:
        return kmh_to_ms(self.speed_kmh)

    @property
    def mean_speed_ms(self) -> np.ndarray:
        """v̄ of each interval, m/s."""
        v = self.speed_ms
        return 0.5 * (v[:-1] + v[1:])

    @property
    def accel_ms2(self) -> np.ndarray:
        """a of each interval, m/s²."""
        return np.diff(self.speed_ms) / self.dt_s

    @property
    def grade_rad(self) -> np.ndarray:
        """Road angle of each interval (mean of its end samples), rad; zeros on a level road."""
        if self.grade_pct is None:
            return np.zeros(self.n_steps)
        return grade_pct_to_rad(0.5 * (self.grade_pct[:-1] + self.grade_pct[1:]))

    @property
    def moving(self) -> np.ndarray:
        """Intervals in which the vehicle moves (v̄ > 0)."""
        return self.mean_speed_ms > 0.0

    # --- totals ---
    @property
    def duration_s(self) -> float:
        return float(self.time_s[-1] - self.time_s[0])

    @property
    def distance_m(self) -> float:
        """Trapezoidal distance (= Σ v̄·dt), m."""
        return float(np.sum(self.mean_speed_ms * self.dt_s))

    @property
    def distance_km(self) -> float:
        return self.distance_m / 1e3

    @property
    def avg_speed_kmh(self) -> float:
        """Distance / duration, stops included (the paper's convention), km/h."""
        return ms_to_kmh(self.distance_m / self.duration_s)

    def repeated(self, times: int) -> DriveCycle:
        """The cycle driven ``times`` times back to back (the last sample of one run is the
        first of the next)."""
        if times < 1:
            raise InputError(f"cycle {self.name!r}: repeat count must be ≥ 1, got {times}")
        dt = self.dt_s
        t = np.concatenate([[0.0], np.cumsum(np.tile(dt, times))]) + self.time_s[0]
        v = np.concatenate([self.speed_kmh[:1], np.tile(self.speed_kmh[1:], times)])
        g = None
        if self.grade_pct is not None:
            g = np.concatenate([self.grade_pct[:1], np.tile(self.grade_pct[1:], times)])
        return DriveCycle(f"{times}x{self.name}", t, v, g, self.source, dict(self.meta))

    def followed_by(self, other: DriveCycle, name: str | None = None) -> DriveCycle:
        """This cycle then ``other``, joined by one interval of ``other``'s first step length (both
        ends are kept; a standstill joint is the usual case)."""
        gap = float(other.dt_s[0])
        t = np.concatenate([self.time_s, self.time_s[-1] + gap + (other.time_s - other.time_s[0])])
        v = np.concatenate([self.speed_kmh, other.speed_kmh])
        g = None
        if self.grade_pct is not None or other.grade_pct is not None:
            g = np.concatenate([_grade_or_zero(self), _grade_or_zero(other)])
        return DriveCycle(name or f"{self.name}+{other.name}", t, v, g, f"{self.source}; {other.source}")

    def with_name(self, name: str) -> DriveCycle:
        return DriveCycle(name, self.time_s, self.speed_kmh, self.grade_pct, self.source, dict(self.meta))


def _grade_or_zero(cycle: DriveCycle) -> np.ndarray:
    return cycle.grade_pct if cycle.grade_pct is not None else np.zeros(cycle.n_samples)


# --------------------------------------------------------------------------- loading
def shipped_cycle_names() -> list[str]:
    return sorted(SHIPPED_CYCLES)


def cycle_path(name: str) -> Path:
    """The shipped file of a cycle name (case-insensitive; the file stem also works)."""
    key = {k.lower(): v for k, v in SHIPPED_CYCLES.items()}.get(name.lower())
    if key is None and (CYCLES_DIR / f"{name.lower()}.csv").is_file():
        key = f"{name.lower()}.csv"
    if key is None:
        from formulations.real_road import real_road_names

        raise InputError(
            f"unknown cycle {name!r}: give a CSV file or one of {', '.join(shipped_cycle_names())} "
            f"(or a GPS log, or a real-road stand-in: {', '.join(real_road_names())})"
        )
    return CYCLES_DIR / key


def load_cycle(name_or_path: str | Path, name: str | None = None) -> DriveCycle:
    """Load a shipped cycle by name, any ``time_s,speed_kmh[,grade_pct]`` CSV file, or a GPS log
    (GPX, or CSV with time and lat/lon: through :func:`formulations.gps.log_to_cycle`), validated
    (DESIGN §6). Errors name the file, the line and the column."""
    text = str(name_or_path)
    path = Path(text)
    if not (path.suffix.lower() in LOG_SUFFIXES or path.exists()):
        if not any(k.lower() == text.lower() for k in SHIPPED_CYCLES):
            from formulations import real_road  # real-road stand-ins go through the log pipeline

            if real_road.is_real_road_name(text):
                cycle = real_road.load_real_road(text)
                return cycle.with_name(name) if name else cycle
        canonical = next((k for k in SHIPPED_CYCLES if k.lower() == text.lower()), text)
        path = cycle_path(text)
        name = name or canonical
    if _is_position_log(path):
        from formulations.gps import log_to_cycle  # GPS logs go through the log pipeline

        return log_to_cycle(path, name=name or path.stem)
    return read_cycle_csv(path, name=name)


def _is_position_log(path: Path) -> bool:
    """GPX/JSON logs, and CSV files without the ``time_s,speed_kmh`` header of a cycle."""
    if path.suffix.lower() in (".gpx", ".json"):
        return True
    if path.suffix.lower() != ".csv" or not path.is_file():
        return False
    with path.open(encoding="utf-8", errors="replace") as fh:
        header = {c.strip().lower() for c in fh.readline().split(",")}
    return not set(REQUIRED_COLUMNS) <= header and bool(header & {"lat", "latitude", "lon", "longitude", "lng"})


def read_csv_strings(path: Path, expected: str) -> pd.DataFrame:
    """A CSV file as strings with stripped column names, blank lines kept as rows (so row i is line
    i + 2 of the file, whatever blank lines it has); an :class:`InputError` if it is empty or unreadable.
    ``expected`` says what the file should hold, for the message."""
    try:
        frame = pd.read_csv(path, dtype=str, keep_default_na=False, skipinitialspace=True, skip_blank_lines=False)
    except pd.errors.EmptyDataError:
        raise InputError(f"{path}: file is empty (expected {expected})") from None
    except (pd.errors.ParserError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: not a readable CSV file ({str(exc).strip().splitlines()[0]})") from None
    frame.columns = [str(c).strip() for c in frame.columns]
    return frame


def read_cycle_csv(path: str | Path, name: str | None = None) -> DriveCycle:
    """Read and validate a cycle CSV (header ``time_s,speed_kmh``, optional ``grade_pct``)."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: cycle file not found")
    frame = read_csv_strings(path, "a header 'time_s,speed_kmh' and rows")
    # trailing blank lines are dropped; blank lines inside stay and are reported as empty values
    blank = (frame.fillna("").astype(str).apply(lambda col: col.str.strip()) == "").all(axis=1).to_numpy()
    n_rows = len(frame) - int(np.argmax(~blank[::-1])) if (~blank).any() else 0
    frame = frame.iloc[:n_rows]
    missing = [c for c in REQUIRED_COLUMNS if c not in frame.columns]
    if missing:
        raise InputError(
            f"{path}: line 1: missing column(s) {', '.join(missing)} (found {', '.join(frame.columns) or 'none'})"
        )
    if frame.empty:
        raise InputError(f"{path}: no data rows after the header")
    columns = {c: _numeric_column(path, frame, c) for c in REQUIRED_COLUMNS + OPTIONAL_COLUMNS if c in frame}
    validate_trace(path, columns["time_s"], columns["speed_kmh"], columns.get("grade_pct"))
    return DriveCycle(
        name=name or path.stem,
        time_s=columns["time_s"],
        speed_kmh=columns["speed_kmh"],
        grade_pct=columns.get("grade_pct"),
        source=str(path),
    )


def _numeric_column(path: Path, frame: pd.DataFrame, column: str) -> np.ndarray:
    raw = frame[column].str.strip()
    values = pd.to_numeric(raw, errors="coerce").to_numpy(dtype=float)
    bad = ~np.isfinite(values)
    if bad.any():
        i = int(np.argmax(bad))
        shown = raw.iloc[i]
        what = "empty value" if shown == "" else f"not a finite number: {shown!r}"
        raise InputError(f"{path}: line {i + 2}, column '{column}': {what}")
    return values


def validate_trace(path, time_s: np.ndarray, speed_kmh: np.ndarray, grade_pct: np.ndarray | None = None) -> None:
    """Raise :class:`InputError` naming the first bad line and column (line 1 is the header)."""
    if time_s.size < 2:
        raise InputError(f"{path}: needs at least two data rows, found {time_s.size}")
    step = np.diff(time_s)
    if (step <= 0).any():
        i = int(np.argmax(step <= 0)) + 1
        raise InputError(
            f"{path}: line {i + 2}, column 'time_s': time must increase "
            f"({time_s[i - 1]:g} s followed by {time_s[i]:g} s)"
        )
    if (speed_kmh < 0).any():
        i = int(np.argmax(speed_kmh < 0))
        raise InputError(f"{path}: line {i + 2}, column 'speed_kmh': negative speed {speed_kmh[i]:g} km/h")
    if (speed_kmh > MAX_SPEED_KMH).any():
        i = int(np.argmax(speed_kmh > MAX_SPEED_KMH))
        raise InputError(
            f"{path}: line {i + 2}, column 'speed_kmh': implausible speed {speed_kmh[i]:g} km/h "
            f"(> {MAX_SPEED_KMH:g} km/h)"
        )
    accel = np.abs(np.diff(kmh_to_ms(speed_kmh))) / step
    if (accel > MAX_ACCEL_MS2).any():
        i = int(np.argmax(accel > MAX_ACCEL_MS2)) + 1
        raise InputError(
            f"{path}: line {i + 2}, column 'speed_kmh': implausible acceleration {accel[i - 1]:.1f} m/s² "
            f"(> {MAX_ACCEL_MS2:g} m/s²) between {time_s[i - 1]:g} s and {time_s[i]:g} s; "
            "smooth a logged trace first (python -m studies.import_gps)"
        )
    if grade_pct is not None and (np.abs(grade_pct) > 60).any():
        i = int(np.argmax(np.abs(grade_pct) > 60))
        raise InputError(
            f"{path}: line {i + 2}, column 'grade_pct': implausible grade {grade_pct[i]:g} % (|grade| > 60 %)"
        )


# --------------------------------------------------------------------------- statistics
def demand_power_w(cycle: DriveCycle, vehicle: Vehicle) -> np.ndarray:
    """Eq. (18): demand power at each sample but the last, W, ``ΔP = v_k·F(v_k, a_k, α_k)/η_t``
    with the forward difference ``a_k = (v_{k+1} − v_k)/dt``.

    This sample-wise form (not the simulation's interval scheme) is what reproduces the paper's
    Table 3 maximum powers: within 0.05 kW on six of the seven public cycles (ECE: 0.19 kW).
    """
    v = cycle.speed_ms[:-1]
    grade = grade_pct_to_rad(cycle.grade_pct[:-1]) if cycle.grade_pct is not None else 0.0
    force = road_load_force_n(vehicle, v, cycle.accel_ms2, grade)
    return v * force / vehicle.transmission_efficiency


def _in_band(speed_kmh: np.ndarray, band_kmh: tuple[float, float]) -> np.ndarray:
    """Samples with lo ≤ v < hi (the Table 3 convention)."""
    lo, hi = band_kmh
    return (speed_kmh >= lo) & (speed_kmh < hi)


def band_share_pct(cycle: DriveCycle, band_kmh: tuple[float, float]) -> float:
    """Share of samples with lo ≤ v < hi, standstill included, % (Table 3 convention)."""
    return float(100.0 * np.mean(_in_band(cycle.speed_kmh, band_kmh)))


def band_speeds_kmh(cycle: DriveCycle, band_kmh: tuple[float, float], moving_only: bool = True) -> np.ndarray:
    """Speeds of the samples inside the band (lo ≤ v < hi), km/h; ``moving_only`` drops standstill
    (v = 0), which a 0-x band otherwise counts. Used for a band's representative speed (eq. 13)."""
    v = cycle.speed_kmh
    mask = _in_band(v, band_kmh) & (v > 0.0) if moving_only else _in_band(v, band_kmh)
    return v[mask]


def power_share_pct(power_w: np.ndarray, band_kw: tuple[float, float]) -> float:
    """Share of samples whose demand power lies in lo ≤ P < hi (kW), %."""
    lo, hi = band_kw
    p_kw = power_w / W_PER_KW
    return float(100.0 * np.mean((p_kw >= lo) & (p_kw < hi)))


@dataclass(frozen=True)
class CycleStatistics:
    """The columns of Tables 3-4 for one cycle."""

    name: str
    duration_s: float
    distance_km: float
    avg_speed_kmh: float
    band_kmh: tuple[float, float]
    band_share_pct: float
    max_power_kw: float
    power_band_kw: tuple[float, float]
    power_share_pct: float

    def as_dict(self) -> dict:
        return {
            "duration_s": self.duration_s,
            "distance_km": self.distance_km,
            "avg_speed_kmh": self.avg_speed_kmh,
            "band_kmh": list(self.band_kmh),
            "band_share_pct": self.band_share_pct,
            "max_power_kw": self.max_power_kw,
            "power_band_kw": list(self.power_band_kw),
            "power_share_pct": self.power_share_pct,
        }


def cycle_statistics(
    cycle: DriveCycle, vehicle: Vehicle, band_kmh: tuple[float, float], power_band_kw: tuple[float, float]
) -> CycleStatistics:
    """Tables 3-4 statistics of ``cycle`` for ``vehicle`` in the given speed and power bands."""
    power = demand_power_w(cycle, vehicle)
    return CycleStatistics(
        name=cycle.name,
        duration_s=cycle.duration_s,
        distance_km=cycle.distance_km,
        avg_speed_kmh=cycle.avg_speed_kmh,
        band_kmh=tuple(band_kmh),
        band_share_pct=band_share_pct(cycle, band_kmh),
        max_power_kw=float(power.max() / W_PER_KW),
        power_band_kw=tuple(power_band_kw),
        power_share_pct=power_share_pct(power, power_band_kw),
    )
