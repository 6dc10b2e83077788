"""Identification study: recovery on synthetic targets, the choice rule, the shipped default, the books with an
auxiliary load and the context hand-over to later studies."""

import numpy as np
import pytest

from iotools.config import load_config
from iotools.paths import paper_values
from studies.common import StudyContext
from studies.identification import (
    CYCLES,
    FREE_MODEL,
    Candidate,
    Problem,
    apply_choice,
    configured_default,
    fit_candidate,
    identify,
    paper_targets,
    shipped_default,
    write_default,
)


@pytest.fixture(scope="module")
def ctx():
    return StudyContext()


def _synthetic(ctx, model, regen, theta):
    problem = Problem(ctx, Candidate.of(model), regen, {c: 1.0 for c in CYCLES})
    return dict(zip(CYCLES, problem.single_kwh(np.asarray(theta, dtype=float)).tolist(), strict=True))


def _recovered_along_identified(fit, truth, tol):
    width = Candidate.of(fit.model).width
    err = (fit.theta - np.asarray(truth)) / width
    identified = [c for c in fit.combinations if c["identified"]]
    assert identified, "no identified combination"
    for c in identified:
        v = np.array([c["vector"][p] for p in fit.parameters])
        assert abs(v @ err) < tol, (c, err)
    return identified


@pytest.mark.parametrize(("model", "regen", "truth"), [
    ("param-pm25", True, (0.8, 1.5)),
    ("map-pm100", False, (1.7, 0.6)),
])
def test_donor_fit_recovers_synthetic_aux_and_scale(ctx, model, regen, truth):
    targets = _synthetic(ctx, model, regen, truth)
    fit = fit_candidate(ctx, model, regen, targets, quick=True)
    assert fit.fit_error_pct < 1e-4
    assert fit.rank == 2  # both unknowns seen by three cycles
    np.testing.assert_allclose(fit.theta, truth, rtol=1e-4, atol=1e-4)
    for p, value in zip(fit.parameters, truth, strict=True):
        lo, hi = fit.profiles[p]["interval"]
        assert lo - 1e-3 <= value <= hi + 1e-3  # the truth lies inside its profile interval


def test_free_model_recovers_the_identified_combinations(ctx):
    truth = (1.0, 0.08, 0.008)
    targets = _synthetic(ctx, FREE_MODEL, True, truth)
    fit = fit_candidate(ctx, FREE_MODEL, True, targets, quick=True)
    assert fit.fit_error_pct < 1e-3
    _recovered_along_identified(fit, truth, tol=2e-3)
    assert fit.singular_values.shape == (3,) and np.all(np.diff(fit.singular_values) <= 0)


def test_fit_residuals_are_relative_errors_of_the_paper_targets(ctx):
    targets = paper_targets()
    assert targets.single_kwh == {c: paper_values()["table7"][c]["single_kwh"] for c in CYCLES}
    fit = fit_candidate(ctx, "param-pm25", True, targets.single_kwh, quick=True)
    for c in CYCLES:
        assert fit.fit_residual_pct[c] == pytest.approx(100 * (fit.single_kwh[c] / targets.single_kwh[c] - 1))
    assert fit.fit_error_pct == pytest.approx(np.sqrt(np.mean(np.square(list(fit.fit_residual_pct.values())))))
    assert fit.surrogate_min_rms_pct == pytest.approx(fit.fit_error_pct, abs=0.05)  # the start agrees with the fit


def test_holdout_targets_are_the_four_distinct_dual_energies():
    t = paper_targets()
    paper = paper_values()
    assert [h.kwh for h in t.holdout] == [paper["table7"][c]["dual_kwh"] for c in CYCLES] + [
        paper["table5"]["primary"]["nedc_energy_kwh"]]
    assert t.designs["optimized"] == (2.4, 1.8, 4.1) and t.designs["primary"] == (2.6, 1.9, 3.7)


def test_choice_rule_on_a_reduced_model_set(ctx):
    models = ("param-pm100", "map-pm25", FREE_MODEL)
    ident = identify(ctx, models, quick=True, premise=False)
    kept = {m: ident.chosen_variant[m][0] for m in models}
    eligible = [m for m in models if Candidate.of(m).eligible]
    assert FREE_MODEL not in eligible
    assert ident.chosen_model == min(eligible, key=lambda m: kept[m].holdout_error_pct)
    delta = ident.targets.delta_pct
    for m in models:
        on, off = ident.variants[m][True], ident.variants[m][False]
        fit, rule = ident.chosen_variant[m]
        if abs(on.fit_error_pct - off.fit_error_pct) > delta:
            assert rule == "fit" and fit.fit_error_pct == min(on.fit_error_pct, off.fit_error_pct)
        else:
            assert rule == "holdout" and fit.holdout_error_pct == min(on.holdout_error_pct, off.holdout_error_pct)
        for h in fit.holdout:
            assert h["error_pct"] == pytest.approx(100 * (h["predicted_kwh"] / h["paper_kwh"] - 1))
        for c in CYCLES:
            s, d = fit.single_kwh[c], fit.dual_kwh["optimized"][c]
            assert fit.saving_pct[c] == pytest.approx(100 * (s - d) / s)


def test_shipped_default_is_the_identified_choice(ctx):
    """The default in data/configs is made by the rule: recompute the identification (all candidates)."""
    ident = identify(ctx, premise=False)
    assert configured_default(load_config()) == shipped_default(ident)


def test_apply_choice_sets_the_run_configuration_unless_the_user_set_it(ctx):
    ident = identify(StudyContext(), ("param-pm25", "map-pm25"), quick=True, premise=False)
    run = StudyContext()
    assert apply_choice(run, ident)
    assert configured_default(run.config) == shipped_default(ident)
    assert run.motor("mg1").loss_scale == shipped_default(ident)["motors"]["loss_scale"]
    assert run.vehicle.auxiliary_power_w == pytest.approx(1e3 * shipped_default(ident)["vehicle"]["auxiliary_power_kw"])
    user = StudyContext(config=load_config(overrides=["motors.model=map-pm49"]))
    assert not apply_choice(user, ident)
    assert user.config.get("motors", "model") == "map-pm49"


def test_write_default_keeps_comments_and_adds_missing_keys(tmp_path):
    from iotools.config import CONFIG_DIR

    for name in ("motors.toml", "vehicle.toml", "strategy.toml"):
        (tmp_path / name).write_text((CONFIG_DIR / name).read_text())
    text = (tmp_path / "motors.toml").read_text().replace("loss_scale", "# removed loss_scale")
    (tmp_path / "motors.toml").write_text(text)
    values = {"motors": {"model": "map-pm25", "loss_scale": 1.25}, "vehicle": {"auxiliary_power_kw": 0.5},
              "strategy": {"regen": False}}
    write_default(values, tmp_path)
    cfg = load_config([tmp_path / n for n in ("motors.toml", "vehicle.toml", "strategy.toml")])
    assert configured_default(cfg) == values
    for name in ("vehicle.toml", "strategy.toml"):  # every comment line of the shipped files is kept
        kept = (tmp_path / name).read_text().splitlines()
        assert [x for x in (CONFIG_DIR / name).read_text().splitlines() if x.startswith("#")] == [
            x for x in kept if x.startswith("#")]
