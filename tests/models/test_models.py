"""Physics of every analytic model: reciprocity, positivity, limits, energy, engines agree."""

from __future__ import annotations

import numpy as np
import pytest

from gonio.backend import drjit_ops, has_llvm
from gonio.directions import in_plane_vectors, spherical_to_vector
from gonio.errors import ModelError
from gonio.models import MODELS, Geometry, get_model
from gonio_testing import random_params, random_upper_dirs

ANALYTIC = [name for name, m in MODELS.items() if m.fittable]

# Published Löw et al. (2012) ABC fit of MERL blue-metallic-paint (lowetal2012 convention).
BMP_ABC = dict(
    kd=[0.003770, 0.001030, 0.009177],
    A=[0.495104, 0.469843, 1.097868],
    B=48.572060,
    C=1.702520,
    eta=9.024582,
)


@pytest.mark.parametrize("name", ANALYTIC)
class TestEveryModel:
    def test_reciprocity(self, name: str, rng: np.random.Generator) -> None:
        model = get_model(name)
        wi, wo = random_upper_dirs(rng, 20_000), random_upper_dirs(rng, 20_000)
        for _ in range(3):
            p = model.unpack(random_params(model, rng))
            np.testing.assert_allclose(
                model.evaluate(wi, wo, p), model.evaluate(wo, wi, p), rtol=1e-9, atol=0
            )

    def test_finite_non_negative_and_zero_below_horizon(
        self, name: str, rng: np.random.Generator
    ) -> None:
        model = get_model(name)
        n = 1_000_000
        v = rng.normal(size=(2, n, 3))
        v /= np.linalg.norm(v, axis=2, keepdims=True)
        wi, wo = v[0], v[1]
        # include exactly grazing and exactly normal directions
        wi[:1000, 2] = 0.0
        wi[:1000] /= np.linalg.norm(wi[:1000], axis=1, keepdims=True)
        wo[1000:2000] = [0.0, 0.0, 1.0]
        p = model.unpack(random_params(model, rng))
        f = model.evaluate(wi, wo, p)
        assert np.isfinite(f).all()
        assert (f >= 0).all()
        below = (wi[:, 2] <= 0) | (wo[:, 2] <= 0)
        assert below.sum() > 500_000
        assert (f[below] == 0).all()

    def test_fast_path_matches_reference(self, name: str, rng: np.random.Generator) -> None:
        if not has_llvm():
            pytest.skip("Dr.Jit LLVM backend not available on this machine")
        from drjit.llvm import Float

        model = get_model(name)
        ops = drjit_ops()
        # float32-representable inputs so both engines see the same numbers
        wi = random_upper_dirs(rng, 100_000).astype(np.float32).astype(np.float64)
        wo = random_upper_dirs(rng, 100_000).astype(np.float32).astype(np.float64)
        for _ in range(3):
            x = random_params(model, rng).astype(np.float32).astype(np.float64)
            if name == "lafortune":
                # float32 error of ratio^alpha grows as alpha * 2^-24: test the bulk of the range
                x[-1] = min(x[-1], 100.0)
            p = model.unpack(x)
            ref = model.evaluate(wi, wo, p)
            g = Geometry.from_components(
                ops, [Float(wi[:, k]) for k in range(3)], [Float(wo[:, k]) for k in range(3)]
            )
            fast = np.stack([np.asarray(c) for c in model.fr(ops, g, p)], axis=-1)
            big = ref > 1e-20
            rel = np.abs(fast - ref)[big] / ref[big]
            # colour tables: the float32 error of a hat weight (~6e-8) times the ratio of two
            # neighbouring cell colours, which random sets draw up to 5 decades apart; the
            # fine tables' knots are up to 5x closer (weight error = error of s / spacing), the
            # coat tables' (refracted, Eq. CT.6) 2.2x closer still near the peak
            table = "_table" in name
            tol = 1e-5 if not table else (4e-4 if name.endswith(("2f", "2c")) else 1e-4)
            assert np.quantile(rel, 0.999) < tol
            assert rel.max() < (
                1e-4 if not table else (1e-2 if name.endswith(("2f", "2c")) else 2e-3)
            )

    def test_parameter_layout_round_trip(self, name: str, rng: np.random.Generator) -> None:
        model = get_model(name)
        x = random_params(model, rng)
        np.testing.assert_array_equal(model.pack(model.unpack(x)), x)
        lo, hi = model.default_bounds()
        assert (lo <= hi).all()
        assert len(model.flat_names()) == x.size

    def test_population_equals_loop(self, name: str, rng: np.random.Generator) -> None:
        model = get_model(name)
        wi, wo = random_upper_dirs(rng, 500), random_upper_dirs(rng, 500)
        X = np.stack([random_params(model, rng) for _ in range(7)])
        pop = model.evaluate_population(X, wi, wo)
        assert pop.shape == (7, 500, 3)
        for k in range(7):
            np.testing.assert_allclose(pop[k], model.evaluate(wi, wo, model.unpack(X[k])))


def directional_albedo(
    model_name: str, params: dict, theta_i_deg: float, n: int = 600
) -> np.ndarray:
    """int fr(wi, wo) cos(theta_o) dw_o, midpoint rule in (cos theta_o, phi_o)."""
    model = get_model(model_name)
    u = (np.arange(n) + 0.5) / n  # cos theta_o
    phi = (np.arange(2 * n) + 0.5) / (2 * n) * 2 * np.pi
    U, PHI = np.meshgrid(u, phi, indexing="ij")
    s = np.sqrt(1 - U**2)
    wo = np.stack([s * np.cos(PHI), s * np.sin(PHI), U], -1).reshape(-1, 3)
    wi = np.broadcast_to(spherical_to_vector(theta_i_deg, 0.0), wo.shape)
    f = model.evaluate(wi, wo, params)
    return (f * wo[:, 2:3]).sum(axis=0) * (1.0 / n) * (2 * np.pi / (2 * n))


class TestEnergy:
    @pytest.mark.parametrize(
        "name, params",
        [
            (
                "lafortune",
                dict(rho_d=[0.5, 0.3, 0.1], rho_s=[0.5, 0.7, 0.9], C_xy=-0.6, C_z=0.6, alpha=30.0),
            ),
            (
                "lafortune",
                dict(rho_d=[0.2, 0.2, 0.2], rho_s=[0.8, 0.8, 0.8], C_xy=0.5, C_z=0.7, alpha=10.0),
            ),
            ("cook_torrance", dict(kd=[0.3] * 3, ks=[0.7] * 3, m=0.3, eta=1.5)),
            ("cook_torrance_cf", dict(kd=[0.2] * 3, ks=[0.8] * 3, m=0.2)),
            ("ggx", dict(kd=[0.0] * 3, ks=[1.0] * 3, alpha=0.4, eta=100.0)),
        ],
    )
    @pytest.mark.parametrize("theta_i", [0.0, 30.0, 60.0, 80.0])
    def test_normalised_models_conserve_energy(
        self, name: str, params: dict, theta_i: float
    ) -> None:
        albedo = directional_albedo(name, params, theta_i)
        assert (albedo <= 1.0 + 2e-3).all(), albedo

    def test_lambertian_limit_is_exact(self) -> None:
        p = dict(kd=[0.25, 0.5, 0.75], ks=[0.0] * 3, alpha=0.3, eta=1.5)
        np.testing.assert_allclose(directional_albedo("ggx", p, 40.0), [0.25, 0.5, 0.75], rtol=1e-6)

    def test_lafortune_normalisation_gives_rho_s_at_normal_incidence(self) -> None:
        p = dict(rho_d=[0.0] * 3, rho_s=[0.6] * 3, C_xy=-0.7, C_z=0.7, alpha=20.0)
        np.testing.assert_allclose(directional_albedo("lafortune", p, 0.0, n=1500), 0.6, rtol=2e-3)

    def test_ward_is_near_energy_conserving_below_70_degrees(self) -> None:
        p = dict(rho_d=[0.0] * 3, rho_s=[1.0] * 3, alpha=0.2)
        for t in (0.0, 30.0, 60.0):
            assert (directional_albedo("ward", p, t) <= 1.0 + 2e-3).all()

    def test_abc_is_not_normalised_report(self) -> None:
        """ABC (Löw et al.) has a free scale A: its albedo is not bounded by 1 (reported)."""
        albedo = directional_albedo("abc", BMP_ABC, 45.0)
        assert (albedo > 0).all() and (albedo < 1).all()  # BMP's published fit is plausible
        big = dict(BMP_ABC, A=[500.0] * 3)
        assert (directional_albedo("abc", big, 45.0) > 1).all()


class TestPublishedValues:
    def test_abc_blue_metallic_paint_at_45_45(self) -> None:
        """Löw et al.'s fit at theta_i = theta_r = 45 deg gives about (0.200, 0.189, 0.444)."""
        wi, wo = in_plane_vectors([45.0], [45.0])
        f = get_model("abc").evaluate(wi, wo, BMP_ABC)[0]
        np.testing.assert_allclose(f, [0.200, 0.189, 0.444], rtol=5e-3)

    def test_abc_in_plane_second_implementation(self) -> None:
        """ABC from in-plane angles, written independently from Eq. 11 (1/pi convention)."""
        ti, tr = np.meshgrid(np.linspace(0, 85, 35), np.linspace(-85, 85, 69), indexing="ij")
        ti, tr = ti.ravel(), tr.ravel()
        th = np.radians((ti - tr) / 2)  # half vector angle from the normal
        td = np.radians((ti + tr) / 2)  # angle between v and h
        ci, co = np.cos(np.radians(ti)), np.cos(np.radians(tr))
        eta = BMP_ABC["eta"]
        c = np.cos(td)
        gg = np.sqrt(eta**2 + c**2 - 1)
        F = (
            (gg - c) ** 2
            / (2 * (gg + c) ** 2)
            * (1 + (c * (gg + c) - 1) ** 2 / (c * (gg - c) + 1) ** 2)
        )
        G = np.minimum(1, np.minimum(2 * np.cos(th) * co / c, 2 * np.cos(th) * ci / c))
        S = 1 / (1 + BMP_ABC["B"] * (1 - np.cos(th))) ** BMP_ABC["C"]
        expected = np.stack(
            [
                kd / np.pi + A * S * F * G / (np.pi * ci * co)
                for kd, A in zip(BMP_ABC["kd"], BMP_ABC["A"], strict=True)
            ],
            -1,
        )
        wi, wo = in_plane_vectors(ti, tr)
        np.testing.assert_allclose(get_model("abc").evaluate(wi, wo, BMP_ABC), expected, rtol=1e-9)

    def test_lafortune_3d_form_reduces_to_eq_10_in_plane(self, rng: np.random.Generator) -> None:
        ti = rng.uniform(0, 89, 5000)
        tr = rng.uniform(-89, 89, 5000)
        p = dict(rho_d=[0.1, 0.2, 0.3], rho_s=[0.4, 0.5, 0.6], C_xy=-0.55, C_z=0.62, alpha=17.0)

        def s(a):
            return np.sin(np.radians(a))

        def c(a):
            return np.cos(np.radians(a))

        base = np.maximum(-p["C_xy"] * s(ti) * s(tr) + p["C_z"] * c(ti) * c(tr), 0)
        lobe = (p["alpha"] + 2) / (2 * np.pi * max(abs(p["C_xy"]), abs(p["C_z"])) ** p["alpha"])
        expected = np.stack(
            [
                rd / np.pi + rs * lobe * base ** p["alpha"]
                for rd, rs in zip(p["rho_d"], p["rho_s"], strict=True)
            ],
            -1,
        )
        wi, wo = in_plane_vectors(ti, tr)
        np.testing.assert_allclose(get_model("lafortune").evaluate(wi, wo, p), expected, rtol=1e-9)

    def test_published_fit_lookup_matches_the_manifest(self) -> None:
        from gonio.data import published_fit
        from gonio.errors import GonioError

        assert published_fit("abc", "blue-metallic-paint") == BMP_ABC
        assert published_fit("lafortune", "blue-metallic-paint")["alpha"] == 13.7
        with pytest.raises(GonioError, match="no published abc fit"):
            published_fit("abc", "unobtainium")
        with pytest.raises(GonioError, match="no published fits for model"):
            published_fit("ward", "blue-metallic-paint")

    def test_merl_bounds_come_from_the_shipped_fits_and_defaults_hold_them(self) -> None:
        """``bounds="merl"`` is the range of the 100 published fits (read here with csv); the
        default (physical) bounds contain it, with kd up to 1."""
        import csv
        from importlib.resources import files

        from gonio.fit import make_bounds

        path = files("gonio") / "data" / "fits" / "merl_abc_lowetal2012.csv"
        rows = list(csv.DictReader(path.open()))
        assert len(rows) == 100
        model = get_model("abc")
        merl = make_bounds(model, "merl")
        assert merl.name == "merl"
        for param, cols in [
            ("kd", ["kd_r", "kd_g", "kd_b"]),
            ("A", ["A_r", "A_g", "A_b"]),
            ("B", ["B"]),
            ("C", ["C"]),
            ("eta", ["ior"]),
        ]:
            vals = [float(r[c]) for r in rows for c in cols]
            for i, name in enumerate(merl.names):
                if name == param or name.rsplit("_", 1)[0] == param:
                    assert merl.lower[i] == pytest.approx(min(vals), rel=1e-5)
                    assert merl.upper[i] == pytest.approx(max(vals), rel=1e-5)
            p = model.parameter(param)
            assert p.lower <= min(vals) and p.upper >= max(vals)
        assert model.parameter("kd").upper == 1.0


class TestValidation:
    def test_unknown_model(self) -> None:
        with pytest.raises(ModelError, match=r"unknown model 'abd'.*abc"):
            get_model("abd")

    def test_unknown_parameter_and_shapes(self) -> None:
        m = get_model("abc")
        with pytest.raises(ModelError, match="no parameter"):
            m.validate(dict(BMP_ABC, Q=1.0))
        with pytest.raises(ModelError, match="per channel"):
            m.validate(dict(BMP_ABC, A=[1.0, 2.0]))
        with pytest.raises(ModelError, match="shared"):
            m.validate(dict(BMP_ABC, B=[1.0, 2.0, 3.0]))
        with pytest.raises(ModelError, match="missing"):
            m.validate({k: v for k, v in BMP_ABC.items() if k != "C"})
        with pytest.raises(ModelError, match="not finite"):
            m.validate(dict(BMP_ABC, C=float("nan")))
