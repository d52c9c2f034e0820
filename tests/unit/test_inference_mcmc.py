"""The emcee posterior: one batch of the forward model per step, a sensible posterior, and an
honest verdict on chains too short to trust."""

import warnings

import numpy as np
import pytest

from granmix import ParameterError, Parameters, fit
from granmix.inference.forward import ForwardModel
from granmix.inference.mcmc import TAU_TOL, ConvergenceWarning, check_ensemble, convergence
from granmix.inference.synthetic import synthetic_data

emcee = pytest.importorskip("emcee")

TRUTH = Parameters()
Z = np.linspace(0.02, 0.98, 30) * TRUTH.layer_height
#: the tester's reproducer: 15 steady heights, sigma 0.02
STEADY15 = synthetic_data(
    TRUTH, [np.inf], np.linspace(0.02, 0.98, 15) * TRUTH.layer_height, sigma=0.02, seed=5
)


def test_walkers_are_one_batch_per_step_and_the_posterior_agrees_with_lsq(monkeypatch):
    d = synthetic_data(TRUTH, [np.inf], Z, sigma=0.02, seed=11)
    start = TRUTH.replace(B=0.3, E=1.5)
    lsq = fit(d, "B,E", params=start)
    sizes = []
    predict = ForwardModel.predict

    def counting(self, x):
        sizes.append(np.atleast_2d(x).shape[0])
        return predict(self, x)

    monkeypatch.setattr(ForwardModel, "predict", counting)
    walkers, steps = 16, 90
    with pytest.warns(ConvergenceWarning):  # 60 steps kept: far fewer than 50 tau
        post = fit(d, "B,E", params=start, method="mcmc", walkers=walkers, steps=steps, seed=1)
    # emcee evaluates the start and then every step's proposals (half the ensemble per move,
    # the stretch move's two halves): all walkers of a half in one call, never one by one
    batches = [s for s in sizes if s >= walkers // 2]
    assert len(batches) >= steps and sum(batches) >= walkers * steps
    assert sizes.count(1) < 40  # the few single calls are the least-squares fit's and final
    assert post.samples is not None and post.samples.shape[1] == 2
    for i, name in enumerate(("B", "E")):
        assert post.estimate[i] == pytest.approx(lsq.estimate[i], abs=1.0 * lsq.std_error[i])
        assert post.std_error[i] == pytest.approx(lsq.std_error[i], rel=0.5)
        assert post.ci_low[i] <= getattr(TRUTH, name) <= post.ci_high[i]
    ds = post.to_dataset()
    assert ds.attrs["method"] == "mcmc" and ds["posterior"].dims == ("sample", "fitted")
    assert "posterior:" in post.summary()


def test_posterior_figures(tmp_path):
    from granmix.figures.fit import plot_fit

    d = synthetic_data(TRUTH, [np.inf], Z, sigma=0.02, seed=13)
    with pytest.warns(ConvergenceWarning):
        post = fit(d, "B,E", params=TRUTH, method="mcmc", walkers=8, steps=20, seed=3)
    paths = plot_fit(post.to_dataset(), tmp_path / "post.png")
    assert [p.name for p in paths] == ["post.png", "post_corner.png"]
    assert all(p.stat().st_size > 1000 for p in paths)


def test_the_figure_says_when_the_chain_did_not_converge():
    from granmix.figures.fit import fit_figure

    with pytest.warns(ConvergenceWarning):
        short = fit(STEADY15, "B", params=TRUTH, method="mcmc", walkers=2, steps=3)
    title = fit_figure(short.to_dataset()).get_suptitle()
    assert "NOT CONVERGED" in title
    lsq = fit(STEADY15, "B", params=TRUTH)
    assert "NOT CONVERGED" not in fit_figure(lsq.to_dataset()).get_suptitle()


def test_same_seed_same_chain():
    d = synthetic_data(TRUTH, [np.inf], Z, sigma=0.02, seed=12)
    with pytest.warns(ConvergenceWarning):
        a = fit(d, "B,E", params=TRUTH, method="mcmc", walkers=8, steps=20, seed=3)
    with pytest.warns(ConvergenceWarning):
        b = fit(d, "B,E", params=TRUTH, method="mcmc", walkers=8, steps=20, seed=3)
    np.testing.assert_array_equal(a.samples, b.samples)


def test_a_chain_of_a_few_steps_is_flagged_not_trusted():
    # the tester's case: 2 walkers x 3 steps gave B 0.35476 +- 0.00088 "identifiable yes" and
    # "autocorrelation time 0 steps", an interval 16 x narrower than least squares'
    with pytest.warns(ConvergenceWarning, match="NOT CONVERGED"):
        r = fit(STEADY15, "B", params=TRUTH.replace(B=0.3), method="mcmc", walkers=2, steps=3)
    assert r.converged is False
    assert np.isnan(r.autocorr_time)
    assert r.notes[0].startswith("NOT CONVERGED")
    text = r.summary()
    assert "time 0 steps" not in text and "autocorrelation time not available" in text
    row = next(line for line in text.splitlines() if line.strip().startswith("B "))
    assert row.split()[-1] == "unconverged"
    assert r.identifiable.tolist() == [True]  # what the data determine is still said
    ds = r.to_dataset()
    assert ds.attrs["mcmc_converged"] == 0 and np.isnan(ds.attrs["autocorr_time"])


def test_a_chain_shorter_than_50_autocorrelation_times_says_how_long_to_run():
    with pytest.warns(ConvergenceWarning, match=r"run at least --steps \d+"):
        r = fit(STEADY15, "B", params=TRUTH.replace(B=0.3), method="mcmc", walkers=8, steps=150)
    assert r.converged is False
    assert 1.0 <= r.autocorr_time < 100  # estimated, but 100 steps kept < 50 tau
    need = int(r.notes[0].rsplit("--steps ", 1)[1])
    assert need >= 1.5 * TAU_TOL * r.autocorr_time > 150


def test_a_long_enough_chain_is_not_flagged_and_covers_the_truth():
    lsq = fit(STEADY15, "B", params=TRUTH.replace(B=0.3))
    with warnings.catch_warnings():
        warnings.simplefilter("error", ConvergenceWarning)
        r = fit(
            STEADY15, "B", params=TRUTH.replace(B=0.3), method="mcmc", walkers=8, steps=3000,
            seed=0,
        )  # fmt: skip
    assert r.converged is True
    assert 2000 >= TAU_TOL * r.autocorr_time and r.autocorr_time >= 1.0
    assert not any("NOT CONVERGED" in n for n in r.notes)
    assert f"autocorrelation time {r.autocorr_time:.3g} steps" in r.summary()
    assert r.summary().splitlines()[2].split()[-1] == "yes"
    assert r.ci_low[0] <= TRUTH.B <= r.ci_high[0]
    # a converged posterior of this nearly linear problem is the least-squares answer
    assert r.std_error[0] == pytest.approx(lsq.std_error[0], rel=0.15)
    assert r.ci_low[0] == pytest.approx(lsq.ci_low[0], abs=0.3 * lsq.std_error[0])
    assert r.ci_high[0] == pytest.approx(lsq.ci_high[0], abs=0.3 * lsq.std_error[0])
    assert r.to_dataset().attrs["mcmc_converged"] == 1


def _ar1(rho, steps, walkers, seed):
    """(steps, walkers, 1) AR(1) chains: integrated autocorrelation time (1 + rho)/(1 - rho)."""
    rng = np.random.default_rng(seed)
    x = np.empty((steps, walkers, 1))
    x[0] = rng.standard_normal((walkers, 1))
    for i in range(1, steps):
        x[i] = rho * x[i - 1] + np.sqrt(1 - rho**2) * rng.standard_normal((walkers, 1))
    return x


def test_the_rule_is_emcees_50_autocorrelation_times():
    # tau = 19 steps: 500 steps are too few, 3000 enough
    for steps, ok in ((500, False), (3000, True)):
        tau = emcee.autocorr.integrated_time(_ar1(0.9, steps, 8, seed=1), tol=0)
        assert tau[0] == pytest.approx(19.0, rel=0.3)
        assert convergence(tau, steps)[0] is ok
    # the estimate on a couple of steps collapses to 0: not available, never "0 steps"
    tau = emcee.autocorr.integrated_time(_ar1(0.9, 2, 8, seed=1), tol=0)
    assert tau[0] < 1.0
    ok, text = convergence(tau, 2)
    assert not ok and "cannot be estimated" in text
    assert not convergence(np.array([np.nan]), 5000)[0]  # a walker that never moved
    assert convergence(np.array([0.5]), TAU_TOL)[0]  # tau below one step counts as one
    assert not convergence(np.array([0.5]), TAU_TOL - 1)[0]
    assert not convergence(np.array([2.0, 30.0]), 1000)[0]  # the slowest coordinate decides


@pytest.mark.parametrize(
    ("walkers", "steps", "fitted", "expect"),
    [
        (3, 100, 1, "walkers=3 must be even"),
        (2, 100, 2, r"walkers=2 must be even and >= 2 x 2 .* = 4"),
        (4.0, 100, 1, "walkers .* must be a whole number, got 4.0"),
        (True, 100, 1, "walkers .* must be a whole number"),
        (4, 2, 1, r"steps=2 is outside the accepted range \[3, inf\)"),
        (4, 10.5, 1, "steps .* must be a whole number"),
    ],
)
def test_ensembles_emcee_cannot_run_are_refused(walkers, steps, fitted, expect):
    with pytest.raises(ParameterError, match=expect):
        check_ensemble(walkers, steps, fitted)


def test_too_few_walkers_are_refused_before_any_model_run(monkeypatch):
    def never(self, x):
        raise AssertionError("the model ran")

    monkeypatch.setattr(ForwardModel, "predict", never)
    with pytest.raises(ParameterError, match=r"walkers=2 must be even and >= 2 x 2"):
        fit(STEADY15, "B,E", params=TRUTH, method="mcmc", walkers=2, steps=100)
    check_ensemble(4, 3, 2)  # the least emcee runs
