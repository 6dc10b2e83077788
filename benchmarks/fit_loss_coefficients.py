"""Regenerate (or check) ``data/components/fitted_loss_coefficients.csv``.

Every row is a fit of the parametric loss (M1 or M3) to one donor map's motoring points (all points, or
those with P ≥ 10 % of P_pk), made by :func:`iotools.components.refit_donor_rows`: bounded least squares on
efficiency with all coefficients ≥ 0, started from NNLS on loss (README, "fitted_loss_coefficients.csv").

    python benchmarks/fit_loss_coefficients.py            # (re)write the EPA/ORNL donors' rows
    python benchmarks/fit_loss_coefficients.py --donor pm49 --donor epa150
    python benchmarks/fit_loss_coefficients.py --check    # refit every row, compare, exit 1 if off

The ADVISOR rows (pm25, pm49, pm100) were made before this script with the same method; ``--check`` shows
that they are reproduced (to the 6 significant digits shipped). They are rewritten only when named, since
the refit differs from them in the 7th digit and the shipped default model must not move.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from a checkout without install

from iotools.components import (  # noqa: E402
    DONORS,
    FITTED_COEFFICIENTS_FILE,
    MODERN_DONORS,
    fitted_coefficients_table,
    refit_donor_rows,
)
from iotools.paths import COMPONENTS_DIR  # noqa: E402

NORM_COLUMNS = ("C_norm", "kc_T2_norm", "ki_w_norm", "ke_w2_norm", "kw_w3_norm", "k1_absT_norm", "kcw_T2w_norm")
RTOL, ATOL = 1e-4, 2e-6  # shipped rows carry 6 significant digits


def formatted(row: dict) -> dict:
    """The table's number formats: powers/speeds to 0.1, coefficients to 6 significant digits, errors to 0.01 pp."""
    out = {}
    for key, value in row.items():
        if isinstance(value, str) or key.startswith("n_points"):
            out[key] = value
        elif key in ("donor_peak_power_w", "donor_corner_speed_rpm"):
            out[key] = f"{value:.1f}"
        elif key.endswith("_pp"):
            out[key] = f"{value:.2f}"
        else:
            out[key] = f"{value:.6g}"
    return out


def deviations(donors) -> list[tuple[str, str, str, float]]:
    """(donor, model, points, largest coefficient deviation beyond the tolerance) for every shipped row."""
    table = fitted_coefficients_table()
    bad = []
    for donor in donors:
        for row in refit_donor_rows(donor):
            ship = table[(table.donor_map == row["donor_map"]) & (table.model == row["model"])
                         & (table.fit_points == row["fit_points"])]
            if len(ship) != 1:
                bad.append((donor, row["model"], row["fit_points"], float("inf")))
                continue
            got = np.array([row[c] for c in NORM_COLUMNS])
            want = ship[list(NORM_COLUMNS)].to_numpy(float)[0]
            excess = np.abs(got - want) - (ATOL + RTOL * np.abs(want))
            if excess.max() > 0:
                bad.append((donor, row["model"], row["fit_points"], float(np.abs(got - want).max())))
    return bad


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--donor", action="append", choices=list(DONORS), help="donor(s) to refit (default: EPA/ORNL)")
    p.add_argument("--check", action="store_true", help="refit every row and compare with the shipped table")
    args = p.parse_args(argv)
    if args.check:
        bad = deviations(DONORS)
        for donor, model, points, dev in bad:
            print(f"{donor} {model} {points}: differs from the refit by {dev:.3g}")
        print("all rows reproduced" if not bad else f"{len(bad)} row(s) differ")
        return 1 if bad else 0
    donors = args.donor or list(MODERN_DONORS)
    path = COMPONENTS_DIR / FITTED_COEFFICIENTS_FILE
    table = pd.read_csv(path, dtype=str, keep_default_na=False)
    names = {DONORS[d] for d in donors}
    new = pd.DataFrame([formatted(r) for d in donors for r in refit_donor_rows(d)]).astype(str)
    kept = table[~table.donor_map.isin(names)]
    order = {name: i for i, name in enumerate(DONORS.values())}
    out = pd.concat([kept, new[table.columns]], ignore_index=True)
    out = out.sort_values("donor_map", key=lambda s: s.map(order), kind="stable")
    out.to_csv(path, index=False, lineterminator="\n")
    print(f"wrote {len(new)} row(s) for {', '.join(donors)} into {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
