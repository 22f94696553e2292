"""Parameter covariance and bootstrap (gonio.fit.uncertainty) against closed forms.

The toy problem is linear in its parameters: Ward with ``alpha`` fixed by its bounds is
``fr_c = rho_d_c / pi + rho_s_c L(alpha)``, and under RMSE (identity transform) the fit is
weighted least squares, whose estimator and covariance are known in closed form:
``theta = (X^T W X)^-1 X^T W y``, ``Cov = (X^T W X)^-1 X^T W Sigma W X (X^T W X)^-1``.
"""

from __future__ import annotations

import numpy as np
import pytest

from gonio.errors import GonioError
from gonio.fit import FitProblem, fit
from gonio.fit.bootstrap import block_counts, bootstrap
from gonio.fit.uncertainty import normal_quantile, parameter_covariance
from gonio.models import get_model
from gonio.samples import SampleTable, capture_geometry

ALPHA = 0.2
TRUTH = {"rho_d": [0.3, 0.2, 0.1], "rho_s": [0.12, 0.08, 0.05], "alpha": ALPHA}
FIXED = {"alpha": (ALPHA, ALPHA)}


def _design(points: int = 40):
    wi, wo, tl = capture_geometry(points=points)
    ward = get_model("ward")
    lobe = ward.evaluate(wi, wo, {"rho_d": [0.0] * 3, "rho_s": [1.0] * 3, "alpha": ALPHA})[:, 0]
    X = np.stack([np.full(lobe.size, 1 / np.pi), lobe], axis=1)
    return wi, wo, tl, X


def _table(y, se, wi, wo, tl, weight=None, with_se=True) -> SampleTable:
    extra = {f"se_{c}": se[:, k] for k, c in enumerate("RGB")} if with_se else {}
    return SampleTable.from_vectors(wi, wo, y, theta_l=tl, weight=weight, extra=extra)


def _wls(X, y, w):
    """Closed-form weighted least squares per channel: estimates (2, 3) and covariances."""
    W = np.diag(w / w.sum())
    A = np.linalg.inv(X.T @ W @ X)
    return A, A @ X.T @ W @ y


def _flat(theta):  # (2, 3) [rho_d; rho_s] x RGB -> Ward's flat order without alpha
    return np.concatenate([theta[0], theta[1]])


def _noisy(seed=3, points=40, weight=None):
    wi, wo, tl, X = _design(points)
    fr = X @ np.array([TRUTH["rho_d"], TRUTH["rho_s"]])
    se = 0.01 * fr + 0.002 * fr.max(axis=0)
    y = fr + se * np.random.default_rng(seed).standard_normal(fr.shape)
    return wi, wo, tl, X, fr, se, y


class TestDeltaMethod:
    def test_sandwich_matches_weighted_least_squares(self) -> None:
        wi, wo, tl, X, _, se, y = _noisy()
        w = np.linspace(1.0, 3.0, len(y))  # unequal fit weights: the sandwich is needed
        table = _table(y, se, wi, wo, tl, weight=w)
        problem = FitProblem(table, "ward", "rmse", bounds=FIXED, engine="numpy")
        A, theta = _wls(X, y, w)
        x = np.append(_flat(theta), ALPHA)
        unc = parameter_covariance(problem, x, scale="stated")
        Wn = w / w.sum()
        for c in range(3):
            expected = A @ X.T @ np.diag(Wn * Wn * se[:, c] ** 2) @ X @ A
            idx = [c, 3 + c]
            np.testing.assert_allclose(unc.cov_z[np.ix_(idx, idx)], expected, rtol=1e-5)
        assert unc.at_bound.tolist() == [False] * 6 + [False]
        assert unc.cov_z[6, 6] == 0.0  # the fixed alpha has no variance

    def test_inverse_variance_weights_give_the_textbook_form(self) -> None:
        wi, wo, tl, X, _, se, y = _noisy()
        c = 1
        table = _table(y, se, wi, wo, tl, weight=1.0 / se[:, c] ** 2)
        problem = FitProblem(table, "ward", "rmse", bounds=FIXED, engine="numpy")
        _, theta = _wls(X, y, 1.0 / se[:, c] ** 2)
        unc = parameter_covariance(problem, np.append(_flat(theta), ALPHA), scale="stated")
        textbook = np.linalg.inv(X.T @ np.diag(1.0 / se[:, c] ** 2) @ X)
        np.testing.assert_allclose(unc.cov_z[np.ix_([c, 3 + c], [c, 3 + c])], textbook, rtol=1e-5)

    def test_covariance_is_the_spread_of_repeated_fits(self) -> None:
        """Monte Carlo: closed-form estimates from 4000 noise draws spread as predicted."""
        wi, wo, tl, X, fr, se, y = _noisy()
        table = _table(y, se, wi, wo, tl)
        problem = FitProblem(table, "ward", "rmse", bounds=FIXED, engine="numpy")
        _, theta = _wls(X, y, np.ones(len(y)))
        unc = parameter_covariance(problem, np.append(_flat(theta), ALPHA), scale="stated")
        rng = np.random.default_rng(11)
        c = 2
        ys = fr[:, c][None] + se[:, c][None] * rng.standard_normal((4000, len(y)))
        est = np.linalg.lstsq(X, ys.T, rcond=None)[0].T  # (4000, 2)
        empirical = np.cov(est, rowvar=False)
        idx = [c, 3 + c]
        np.testing.assert_allclose(unc.cov_z[np.ix_(idx, idx)], empirical, rtol=0.08)

    def test_fit_reaches_the_closed_form_and_reports_intervals(self) -> None:
        wi, wo, tl, X, _, se, y = _noisy()
        table = _table(y, se, wi, wo, tl)
        res = fit(table, "ward", "rmse", optimizer="hybrid", bounds=FIXED, engine="numpy")
        _, theta = _wls(X, y, np.ones(len(y)))
        np.testing.assert_allclose(res.x[:6], _flat(theta), rtol=1e-6, atol=1e-9)
        rec = res.material.provenance["uncertainty"]
        assert rec["method"] == "delta" and rec["noise"].startswith("stated")
        p = rec["parameters"]["rho_s_g"]
        q = normal_quantile(0.95)
        assert p["upper"] - p["value"] == pytest.approx(q * p["se"], rel=1e-9)
        assert 0.5 < rec["chi2_red"] < 1.5

    def test_residual_variance_scaling(self) -> None:
        wi, wo, tl, X, _, se, y = _noisy()
        _, theta = _wls(X, y, np.ones(len(y)))
        x = np.append(_flat(theta), ALPHA)
        scaled = {}
        for factor in (0.5, 2.0):  # stated errors too small / too large by 2
            problem = FitProblem(
                _table(y, se * factor, wi, wo, tl), "ward", "rmse", bounds=FIXED, engine="numpy"
            )
            auto = parameter_covariance(problem, x)
            stated = parameter_covariance(problem, x, scale="stated")
            scaled[factor] = parameter_covariance(problem, x, scale="residual")
            chi2 = auto.chi2_red
            assert chi2 == pytest.approx(1.0 / factor**2, rel=0.25)
            assert auto.scale == pytest.approx(max(1.0, chi2))
            np.testing.assert_allclose(scaled[factor].cov_z, chi2 * stated.cov_z, rtol=1e-12)
        # scaled by the residuals, the answer no longer depends on the stated level
        np.testing.assert_allclose(scaled[0.5].cov_z, scaled[2.0].cov_z, rtol=1e-9)

    def test_without_standard_errors_the_residuals_set_the_noise(self) -> None:
        wi, wo, tl, X, fr, _, _ = _noisy()
        sigma = 0.004
        y = fr + sigma * np.random.default_rng(5).standard_normal(fr.shape)
        table = _table(y, None, wi, wo, tl, with_se=False)
        problem = FitProblem(table, "ward", "rmse", bounds=FIXED, engine="numpy")
        _, theta = _wls(X, y, np.ones(len(y)))
        unc = parameter_covariance(problem, np.append(_flat(theta), ALPHA))
        assert unc.noise.startswith("residuals")
        textbook = sigma**2 * np.linalg.inv(X.T @ X)
        np.testing.assert_allclose(unc.cov_z[np.ix_([0, 3], [0, 3])], textbook, rtol=0.25)

    def test_log_parameters_get_positive_asymmetric_intervals(self) -> None:
        wi, wo, tl, _, _, se, y = _noisy()
        table = _table(y, se, wi, wo, tl)
        res = fit(table, "ward", "m2", optimizer="hybrid", engine="numpy")
        p = res.material.provenance["uncertainty"]["parameters"]["alpha"]
        assert 0 < p["lower"] < p["value"] < p["upper"]
        # symmetric in log10: value / lower == upper / value
        assert p["value"] / p["lower"] == pytest.approx(p["upper"] / p["value"], rel=1e-9)

    def test_err_has_no_delta_method(self) -> None:
        wi, wo, tl, _, _, se, y = _noisy(points=20)
        problem = FitProblem(_table(y, se, wi, wo, tl), "ward", "err", engine="numpy")
        with pytest.raises(GonioError, match="sum-of-squares"):
            parameter_covariance(problem, problem.bounds.centre())
        res = fit(_table(y, se, wi, wo, tl), "ward", "err", optimizer="hybrid", engine="numpy")
        assert res.material.provenance["uncertainty"]["method"] is None


class TestBootstrap:
    def _problem(self):
        wi, wo, tl, X, _, se, y = _noisy(points=30)
        table = _table(y, se, wi, wo, tl)
        table.extra["column"] = np.arange(len(table))
        problem = FitProblem(table, "ward", "rmse", bounds=FIXED, engine="numpy")
        _, theta = _wls(X, y, np.ones(len(y)))
        return problem, np.append(_flat(theta), ALPHA)

    def test_block_counts_keep_each_capture_and_draw_runs(self) -> None:
        problem, _ = self._problem()
        t = problem.table
        counts = block_counts(t, np.random.default_rng(0), block=5)
        for v in t.theta_l_values():
            rows = np.abs(t.theta_l - v) < 1e-6
            assert counts[rows].sum() == rows.sum()
        assert counts.sum() == len(t)
        # with one block as long as a capture, each capture is drawn whole, once
        whole = block_counts(t, np.random.default_rng(0), block=10_000)
        assert np.all(whole == 1)
        mixed = block_counts(t, np.random.default_rng(2), block=3, captures=True)
        assert mixed.sum() == len(t)

    def test_circular_blocks_draw_every_column_equally_often(self) -> None:
        """Circular blocks: each column, the first and last of a capture included, is drawn
        once per replicate on average (Kunsch's moving blocks draw the end columns of a
        capture about 1/block as often)."""
        problem, _ = self._problem()
        t = problem.table
        rng = np.random.default_rng(5)
        mean = np.mean([block_counts(t, rng, block=6) for _ in range(3000)], axis=0)
        assert np.allclose(mean, 1.0, atol=0.08), (mean.min(), mean.max())

    def test_same_seed_same_draws(self) -> None:
        problem, x = self._problem()
        a = bootstrap(problem, x, 6, seed=4)
        b = bootstrap(problem, x, 6, seed=4)
        c = bootstrap(problem, x, 6, seed=5)
        assert np.array_equal(a.draws, b.draws)
        assert not np.array_equal(a.draws, c.draws)
        assert a.as_dict()["draws"] == 6

    @pytest.mark.slow
    def test_workers_give_the_same_draws(self) -> None:
        problem, x = self._problem()
        seen = []
        one = bootstrap(problem, x, 8, seed=9)
        two = bootstrap(problem, x, 8, seed=9, workers=2, progress=seen.append)
        assert np.array_equal(one.draws, two.draws)
        assert seen[-1] == 8

    def test_bootstrap_spread_matches_the_closed_form(self) -> None:
        """Independent samples (block 1): the bootstrap covariance is the sandwich's."""
        problem, x = self._problem()
        delta = parameter_covariance(problem, x, scale="stated")
        boot = bootstrap(problem, x, 150, seed=2, block=1)
        for k in range(6):
            ratio = boot.se_z[k] / delta.se_z[k]
            assert 0.7 < ratio < 1.4, (problem.bounds.names[k], ratio)

    def test_bad_arguments(self) -> None:
        problem, x = self._problem()
        for kwargs, match in (
            ({"n": 1}, "at least 2"),
            ({"n": 3, "block": 0}, "block"),
            ({"n": 3, "workers": 0}, "workers"),
        ):
            n = kwargs.pop("n")
            with pytest.raises(GonioError, match=match):
                bootstrap(problem, x, n, **kwargs)
        with pytest.raises(GonioError, match="scaling"):
            parameter_covariance(problem, x, scale="bogus")
