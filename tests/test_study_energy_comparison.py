"""Table 7 and the data of Figs 3, 6-9 from the energy-comparison study."""

import numpy as np
import pytest

from studies.common import StudyContext
from studies.energy_comparison import run


@pytest.fixture(scope="module")
def result():
    return run(StudyContext())


def test_table7_keys_and_consistency(result):
    for name in ("NEDC", "UDDS", "WLTC", "WLTC_3b"):
        e = result.results[name]
        assert set(e) >= {"single_kwh", "dual_kwh", "saving_pct", "single_final_soc", "dual_final_soc"}
        # energy is ΔSOC × 360 V × 145 Ah (the paper's figure): check it from the final SOC
        assert e["single_kwh"] == pytest.approx((0.9 - e["single_final_soc"]) * 360 * 145 / 1e3, rel=1e-12)
        assert e["saving_pct"] == pytest.approx(100 * (1 - e["dual_kwh"] / e["single_kwh"]), rel=1e-12)
        # plausible consumption of a 1750 kg car: 90-250 Wh/km
        assert 0.09 < e["single_kwh"] / e["distance_km"] < 0.25


def test_sensitivity_covers_models_and_regen(result):
    table = result.tables["energy_sensitivity"]
    assert set(table.regen) == {True, False}
    assert table.motor_model.nunique() == 6
    # without regeneration every car needs more energy than with it
    pivot = table.pivot_table(index=["motor_model", "cycle"], columns="regen", values="single_kwh")
    assert np.all(pivot[False] > pivot[True])


def test_figure_data_present(result):
    t = result.tables
    assert set(t["fig3_efficiency_maps"].motor) == {"MG1", "MG2", "baseline"}
    eff = t["fig3_efficiency_maps"].efficiency.dropna()
    assert eff.between(0.3, 1.0).all()
    fig6 = t["fig6_udds"]
    assert set(fig6["mode"]) <= {"mg1", "mg2", "dual", "stop"} and len(fig6) == 1369
    soc = t["fig9_soc_5udds"]
    assert len(soc) == 5 * 1369 + 1 and soc.soc_single.iloc[0] == 0.9
    assert np.all(np.diff(soc.soc_single) < 1e-3)  # SOC only rises a little under regeneration
