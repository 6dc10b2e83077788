"""The repair steps of the log pipeline, each a function of arrays: great-circle distance between fixes,
held-fix/outage repair, de-hold of sample-and-hold speed logs and the centred moving average."""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

import numpy as np

from formulations.errors import InputError
from formulations.units import kmh_to_ms

DEFAULT_STOP_SPEED_KMH = 15.0  # held fixes after a slower step are a genuine stop



DEFAULT_MAX_JUMP_SPEED_KMH = 250.0  # an apparent speed above this between fixes is a jump (outage)



DEFAULT_DEHOLD_STOP_KMH = 0.5  # runs of logged speed below this are stops (kept flat by de-hold)



# The longest window accepted, s: 10 minutes already averages a whole urban trip into one speed (the stand-ins use
# 3 s, the default is 5 s); a longer one is a typo (1e12 would ask for a 7 TiB padded array), not a filter.
MAX_SMOOTH_S = 600.0


EARTH_RADIUS_M = 6371008.8  # IUGG mean Earth radius R1 = (2a + b)/3 of the WGS 84 ellipsoid, m



def haversine_m(lat1_deg, lon1_deg, lat2_deg, lon2_deg) -> np.ndarray:
    """Great-circle (haversine) distance between points on a sphere of radius :data:`EARTH_RADIUS_M`.

    The radius is 6 371 008.8 m, the IUGG mean Earth radius R1 of WGS 84.

    Parameters
    ----------
    lat1_deg, lon1_deg : array_like
        Latitude and longitude of the first points, degrees.
    lat2_deg, lon2_deg : array_like
        Latitude and longitude of the second points, degrees; all four broadcast together.

    Returns
    -------
    ndarray
        Distance, m, of the broadcast shape of the inputs.
    """
    p1, p2 = np.radians(lat1_deg), np.radians(lat2_deg)
    dphi = p2 - p1
    dlam = np.radians(np.asarray(lon2_deg) - np.asarray(lon1_deg))
    h = np.sin(0.5 * dphi) ** 2 + np.cos(p1) * np.cos(p2) * np.sin(0.5 * dlam) ** 2
    return 2.0 * EARTH_RADIUS_M * np.arcsin(np.sqrt(np.clip(h, 0.0, 1.0)))



# --------------------------------------------------------------------------- processing
@dataclass(frozen=True)
class FixRepair:
    """Result of :func:`repair_fixes`: which fixes are kept and what was repaired."""

    keep: np.ndarray  # bool per fix
    restart: np.ndarray  # bool per fix: a kept fix after a discontinuity (its step distance is not counted)
    held_fixes: int  # fixes identical to the last kept fix while moving (treated as missing)
    outages: int  # runs of held fixes (each one outage)
    longest_gap_s: float  # longest time between consecutive kept fixes (outages and logging gaps)
    jumps: int  # fixes dropped for an implausible apparent speed
    stop_fixes: int  # fixes identical to the last kept fix after slowing down (genuine stop)
    discontinuities: int  # jumps to a position the track then goes on from (a gap in the log)
    discontinuity_m: float  # the distance of those jumps, not counted



def repair_fixes(
    time_s: np.ndarray,
    lat_deg: np.ndarray,
    lon_deg: np.ndarray,
    *,
    stop_speed_kmh: float = DEFAULT_STOP_SPEED_KMH,
    max_jump_speed_kmh: float = DEFAULT_MAX_JUMP_SPEED_KMH,
) -> FixRepair:
    """Decide, in one forward pass, which GPS fixes to keep (held-fix / outage / jump repair).

    Parameters
    ----------
    time_s : ndarray
        Time of each fix, s, strictly increasing, shape (n_fixes,).
    lat_deg, lon_deg : ndarray
        Position of each fix, degrees, shape (n_fixes,).
    stop_speed_kmh : float
        A fix identical to the last kept fix is a genuine stop if the step speed into it was below this, km/h.
    max_jump_speed_kmh : float
        An apparent speed above this from the last kept fix is an implausible jump, km/h; must exceed
        ``stop_speed_kmh``.

    Returns
    -------
    FixRepair
        The kept fixes, the restarts after discontinuities, and the repair counts.

    Notes
    -----
    Each fix is judged against the last kept fix (the rule of data/real_road/README.md). A fix identical
    to it is a genuine stop if the step speed into the last kept fix was below ``stop_speed_kmh``, otherwise
    a missing fix (frozen receiver, tunnel); the log starts as if from a stop. A fix whose apparent speed
    from the last kept fix exceeds ``max_jump_speed_kmh`` is treated as an outage:

    - an isolated outlier (away and straight back) is dropped;
    - after a "stop" of identical fixes from which the jump becomes plausible, that stop was a frozen fix
      and its fixes become missing;
    - a jump that no outage explains and from which the track goes on is a discontinuity of the log (fixes
      lost with their time stamps): its distance is not counted (``discontinuity_m``).

    Missing fixes are dropped, so the cumulative distance is later interpolated linearly in time across them.
    """
    if not (stop_speed_kmh >= 0 and max_jump_speed_kmh > stop_speed_kmh):
        raise InputError(
            f"need 0 ≤ stop_speed_kmh < max_jump_speed_kmh, got {stop_speed_kmh:g} and {max_jump_speed_kmh:g}"
        )
    n = time_s.size
    keep = np.zeros(n, dtype=bool)
    keep[0] = True
    restart = np.zeros(n, dtype=bool)
    skipped_m = 0.0
    stop_ms, jump_ms = kmh_to_ms(stop_speed_kmh), kmh_to_ms(max_jump_speed_kmh)

    def speed(a: int, b: int) -> float:
        return float(haversine_m(lat_deg[a], lon_deg[a], lat_deg[b], lon_deg[b])) / (time_s[b] - time_s[a])

    last, v_in = 0, 0.0  # the log starts as if from a stop: identical first fixes are standstill
    run_start = 0  # first kept fix of the run of identical kept fixes that ends at ``last``
    held = outages = jumps = stops = 0
    in_outage = False
    for i in range(1, n):
        if lat_deg[i] == lat_deg[last] and lon_deg[i] == lon_deg[last]:
            if v_in < stop_ms:
                keep[i], last, v_in, in_outage = True, i, 0.0, False
                stops += 1
            else:
                held += 1
                outages += not in_outage
                in_outage = True
            continue
        v = speed(last, i)
        if v > jump_ms:
            if i + 1 < n and speed(last, i + 1) <= jump_ms and speed(i, i + 1) > jump_ms:
                jumps += 1  # an isolated outlier: away and straight back
                continue
            if run_start < last and speed(run_start, i) <= jump_ms:
                # the "stop" before an impossible jump was a frozen fix: its fixes become missing
                reclassified = last - run_start
                keep[run_start + 1 : last + 1] = False
                stops -= reclassified
                held += reclassified
                outages += 1
                last = run_start
                v = speed(last, i)
            else:
                # the track goes on from the new position: a gap in the log (fixes lost with their time
                # stamps); the jump's distance is not counted, as no speed can be assigned to it
                restart[i] = True
                skipped_m += float(haversine_m(lat_deg[last], lon_deg[last], lat_deg[i], lon_deg[i]))
                keep[i], last, run_start, v_in, in_outage = True, i, i, 0.0, False
                continue
        keep[i], last, run_start, v_in, in_outage = True, i, i, v, False
    kept_t = time_s[keep]
    longest = float(np.max(np.diff(kept_t))) if kept_t.size > 1 else 0.0
    return FixRepair(keep, restart, held, outages, longest, jumps, stops, int(restart.sum()), skipped_m)



def moving_average(values: np.ndarray, window: float) -> np.ndarray:
    """Smooth a 1 Hz trace with a centred moving average.

    Parameters
    ----------
    values : ndarray
        The samples (e.g. speed, km/h), shape (n,).
    window : float
        Window length in samples (s at 1 Hz), rounded up to an odd count; 0 or 1 switches the filter off.

    Returns
    -------
    ndarray
        The smoothed samples, shape (n,); a copy of ``values`` when the filter is off or ``n < 2``.

    Raises
    ------
    InputError
        If ``window`` is negative or not finite.

    Notes
    -----
    The ends are padded by repeating the end value. The filter keeps speeds ≥ 0 and stops of more than
    ``window`` samples at exactly 0, and changes the distance only through the end padding.
    """
    n = odd_window(window)
    values = np.asarray(values, dtype=float)
    if n <= 1 or values.size < 2:
        return values.copy()
    h = n // 2
    padded = np.pad(values, h, mode="edge")
    c = np.concatenate([[0.0], np.cumsum(padded)])
    return (c[n:] - c[:-n]) / n



def odd_window(window: float) -> int:
    """The moving-average window in samples: ``window`` rounded up to an odd count (0 stays 0).

    Parameters
    ----------
    window : float
        Window, samples at 1 Hz (s), in [0, :data:`MAX_SMOOTH_S`].

    Returns
    -------
    int
        Odd sample count (or 0).

    Raises
    ------
    InputError
        If the window is not a number in range.
    """
    if not (isinstance(window, numbers.Real) and not isinstance(window, bool) and 0 <= window <= MAX_SMOOTH_S):
        raise InputError(f"smoothing window (smooth_s, --smooth-s) must be a number in [0, {MAX_SMOOTH_S:g}] s "
                         f"(samples at 1 Hz), got {window!r}")
    n = int(math.ceil(window))
    return n + 1 if n > 0 and n % 2 == 0 else n



def dehold(
    time_s: np.ndarray, speed_kmh: np.ndarray, *, stop_speed_kmh: float = DEFAULT_DEHOLD_STOP_KMH
) -> tuple[np.ndarray, int]:
    """Replace sample-and-hold runs by linear interpolation between the first samples of the runs.

    Each run of identical consecutive values is taken as fresh when it first appears. Runs with a value below
    ``stop_speed_kmh`` keep their last sample as well (a stop stays flat); the last sample of the log is
    always kept.

    Parameters
    ----------
    time_s : ndarray
        Sample times, s, increasing, shape (n,).
    speed_kmh : ndarray
        Logged speed, km/h, shape (n,).
    stop_speed_kmh : float
        Runs below this speed, km/h, are stops.

    Returns
    -------
    speed_kmh : ndarray
        The de-held speed at ``time_s``, km/h, shape (n,).
    replaced : int
        Number of held samples replaced by interpolation.

    Raises
    ------
    InputError
        If ``stop_speed_kmh`` is negative or not finite.
    """
    if not (math.isfinite(stop_speed_kmh) and stop_speed_kmh >= 0):
        raise InputError(f"de-hold: stop_speed_kmh must be a finite number ≥ 0 km/h, got {stop_speed_kmh!r}")
    v = np.asarray(speed_kmh, dtype=float)
    first = np.concatenate([[True], v[1:] != v[:-1]])
    last = np.concatenate([v[1:] != v[:-1], [True]])
    knots = first | (last & (v < stop_speed_kmh))
    knots[-1] = True
    out = np.interp(time_s, time_s[knots], v[knots])
    return out, int((~knots).sum())
