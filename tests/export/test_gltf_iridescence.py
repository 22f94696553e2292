"""glTF's KHR_materials_iridescence as gonio evaluates it (`gonio.export.gltf_iridescence`), and
a thin-film material's glTF export: the film one to one, scored as the extension draws it."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from gonio.backend import NUMPY, has_llvm
from gonio.errors import GonioError
from gonio.export.gltf import read_gltf, write_gltf
from gonio.export.gltf_iridescence import GltfIridescence, _sensitivity, iridescent_fresnel
from gonio.export.targets import export_to
from gonio.material import Material, sample_material
from gonio.models import get_model
from gonio.models.thin_film import film_reflectance
from gonio_testing import drjit_relative_errors

FILM = {"ks": [1.0, 1.0, 1.0], "alpha": 0.15, "d": 400.0, "eta_film": 1.6}
BASE = {"base_color": [0.2, 0.1, 0.05], "metallic": 0.0, "roughness": 0.4, "ior": 1.5}
BASE |= {"specular": 1.0, "specular_color": [1.0, 1.0, 1.0]}


def _cmf() -> tuple[np.ndarray, np.ndarray]:
    import colour

    cmfs = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"]
    return np.asarray(cmfs.wavelengths, float), np.asarray(cmfs.values, float)


def _xyz_to_rgb() -> np.ndarray:
    import colour

    return np.asarray(colour.RGB_COLOURSPACES["sRGB"].matrix_XYZ_to_RGB, float)


@pytest.mark.parametrize(
    ("opd", "tol"), [(0.0, 0.002), (150.0, 0.01), (300.0, 0.01), (1000.0, 0.03)]
)
def test_sensitivity_is_the_fourier_transform_of_the_cie_observer(opd: float, tol: float) -> None:
    """The extension's Gaussian fit: the XYZ observer's cosine transform at ``opd`` (nm),
    normalised by the integral of y-bar (colour-science's tabulated CIE 1931); the fit's own
    error grows with the path, to ~0.03 at 1000 nm."""
    lam, cmf = _cmf()
    w = np.gradient(lam)
    exact = (cmf * (np.cos(2 * np.pi * opd / lam) * w)[:, None]).sum(0) / (cmf[:, 1] * w).sum()
    rgb = np.array([float(v[0]) for v in _sensitivity(NUMPY, np.array([opd]), [0.0] * 3)])
    np.testing.assert_allclose(np.linalg.solve(_xyz_to_rgb(), rgb), exact, atol=tol)


def _per_wavelength(cos1: float, n2: float, d: float, f0: float) -> np.ndarray:
    """The extension's film, computed a second way: its interfaces and two orders at every
    wavelength, integrated against the CIE observer (the oscillating part in linear sRGB)."""
    lam, cmf = _cmf()
    w = np.gradient(lam)

    def schlick(r: float, c: float) -> float:
        return r + (1 - r) * (1 - c) ** 5

    cos2 = np.sqrt(1 - (1 - cos1**2) / n2**2)
    r12 = schlick(((n2 - 1) / (n2 + 1)) ** 2, cos1)
    n3 = (1 + np.sqrt(f0 + 1e-4)) / (1 - np.sqrt(f0 + 1e-4))
    r23 = schlick(((n3 - n2) / (n3 + n2)) ** 2, cos2)
    phi = np.pi + (np.pi if n3 < n2 else 0.0)
    r = np.clip(r12 * r23, 1e-5, 0.9999)
    rs = (1 - r12) ** 2 * r23 / (1 - r)
    osc = sum(
        (rs - (1 - r12))
        * r ** (m / 2)
        * 2
        * np.cos(2 * np.pi * m * 2 * n2 * d * cos2 / lam + m * phi)
        for m in (1, 2)
    )
    xyz = (cmf * (osc * w)[:, None]).sum(0) / (cmf[:, 1] * w).sum()
    return r12 + rs + _xyz_to_rgb() @ xyz


@pytest.mark.parametrize(
    ("cos1", "n2", "d", "f0", "tol"),
    [(1.0, 1.3, 300.0, 0.04, 0.01), (0.6, 2.0, 250.0, 0.04, 0.01), (0.9, 1.6, 500.0, 0.5, 0.03)],
)
def test_film_fresnel_equals_a_per_wavelength_evaluation(cos1, n2, d, f0, tol) -> None:
    """Within the Gaussian fit's error times the orders' weight (larger on a bright base)."""
    got = np.array(
        [float(v[0]) for v in iridescent_fresnel(NUMPY, np.array([cos1]), n2, d, [f0] * 3)]
    )
    np.testing.assert_allclose(got, _per_wavelength(cos1, n2, d, f0), atol=tol)


@pytest.mark.parametrize(("n2", "d"), [(1.3, 200.0), (1.3, 600.0), (2.0, 200.0), (2.0, 600.0)])
def test_at_normal_incidence_the_film_is_close_to_the_exact_airy_film(n2: float, d: float) -> None:
    """Where Schlick is exact (normal incidence) the extension's film is within 0.012 of
    gonio's exact Airy series (Eq. TF.4, D65 sRGB) on a glass base (measured 0.0094 at most,
    index 2 / 600 nm): its illuminant (equal energy) and its two orders are all that differ;
    a phase off by pi would flip the oscillating part, twice its amplitude, beyond the bound
    on these films."""
    c = np.array([1.0])
    got = np.array([float(v[0]) for v in iridescent_fresnel(NUMPY, c, n2, d, [0.04] * 3)])
    exact = np.array([float(v[0]) for v in film_reflectance(NUMPY, c, d, n2, 1.5, 0.0)])
    print(f"\nfilm {n2:g} / {d:g} nm: |glTF - exact| {np.abs(got - exact).max():.4f}")
    assert np.abs(got - exact).max() < 0.012


@pytest.mark.skipif(not has_llvm(), reason="needs Dr.Jit LLVM")
def test_drjit_path_equals_the_numpy_reference() -> None:
    for metallic, n2, d_nm in ((0.0, 1.6, 380.0), (1.0, 1.3, 700.0)):
        p = {**BASE, "metallic": metallic, "iridescence_ior": n2, "iridescence_thickness": d_nm}
        rel = drjit_relative_errors(GltfIridescence(), p, seed=5)
        # float32: the film's sum of orders cancels in places (rel. 1e-2 at the worst sample)
        assert np.quantile(rel, 0.999) < 1e-4 and rel.max() < 2e-2, rel.max()


def test_gltf_file_round_trips_the_film(tmp_path: Path) -> None:
    params = {**BASE, "iridescence_ior": 1.45, "iridescence_thickness": 320.0}
    path = write_gltf(Material(GltfIridescence(), params, name="film"), tmp_path / "f.gltf")
    ext = json.loads(path.read_text())["materials"][0]["extensions"]["KHR_materials_iridescence"]
    assert ext == {
        "iridescenceFactor": 1.0,
        "iridescenceIor": 1.45,
        "iridescenceThicknessMinimum": 320.0,
        "iridescenceThicknessMaximum": 320.0,
    }
    back, _ = read_gltf(path)
    assert back.model.name == "gltf_pbr_iridescence" and back.params == params
    doc = json.loads(path.read_text())
    doc["materials"][0]["extensions"]["KHR_materials_iridescence"]["iridescenceFactor"] = 0.5
    (tmp_path / "half.gltf").write_text(json.dumps(doc))
    with pytest.raises(GonioError, match=r"factor 0\.5"):
        read_gltf(tmp_path / "half.gltf")


def _source(**base) -> Material:
    return Material(get_model("thin_film"), {**FILM, **base}, name="film", channels="srgb_linear")


def test_a_thin_film_reaches_gltf_one_to_one_and_is_scored_as_drawn(tmp_path: Path) -> None:
    """A film on glass: the glTF file holds it (thickness and index exactly the source's),
    the read-back material is the extension's BRDF, and it is closer to the source than the
    same target without the film (the note gives that figure). OpenPBR gets the same film one
    to one (thickness in micrometres), as MaterialX evaluates it, and beats its film-less fit
    too."""
    src = _source(eta=1.5, kappa=0.0, kd=[0.05, 0.05, 0.05])
    table = sample_material(src, theta_i=(0.0, 20.0, 40.0, 60.0), step=2.0)
    res = export_to(src, "gltf", tmp_path / "f.gltf", table=table)
    assert res.material.model.name == "gltf_pbr_iridescence"
    ext = json.loads(res.path.read_text())["materials"][0]["extensions"]
    assert ext["KHR_materials_iridescence"]["iridescenceThicknessMaximum"] == 400.0
    assert ext["KHR_materials_iridescence"]["iridescenceIor"] == 1.6
    note = res.limitation()
    without = float(note.split("without it ΔE00 max ", 1)[1].split(":")[0])
    assert max(res.de00.values()) < without
    from gonio.export.openpbr import read_inputs

    opbr = export_to(src, "openpbr", tmp_path / "f.mtlx", table=table)
    assert opbr.material.model.name == "openpbr_surface_film"
    inputs, _ = read_inputs(opbr.path)
    assert inputs["thin_film_thickness"] == pytest.approx(0.4, rel=1e-6)  # float32 in the file
    assert inputs["thin_film_ior"] == pytest.approx(1.6, rel=1e-6)
    without = float(opbr.limitation().split("without it ΔE00 max ", 1)[1].split(":")[0])
    assert max(opbr.de00.values()) < without


def test_a_film_the_extension_draws_worse_is_left_out_and_said_so(tmp_path: Path) -> None:
    """A 34 nm, index 2.46 film on a conductor (the thin_film fit of the GCMS example): the
    extension (index from colour, no extinction) draws it far from gonio's film, so the plain
    glTF fit is written and the note gives both figures."""
    src = _source(d=33.9, eta_film=2.46, eta=3.05, kappa=1.15, kd=[0.42, 0.14, 0.02])
    table = sample_material(src, theta_i=(0.0, 20.0, 40.0, 60.0), step=2.0)
    res = export_to(src, "gltf", tmp_path / "f.gltf", table=table)
    assert res.material.model.name == "gltf_pbr"
    assert "was left out: with it ΔE00 max" in res.limitation()
    assert "KHR_materials_iridescence" not in res.path.read_text()


def test_a_fitted_film_is_written_when_it_is_closer_and_the_note_says_so(tmp_path: Path) -> None:
    """``film="fitted"`` refines the one-to-one fit with the film's thickness and index free
    near gonio's: glTF draws a film with Schlick interfaces, two orders and no base extinction,
    so on a metal other values are closer in colour. The closest of the three fits is written
    (never farther than one to one), and the note gives gonio's film and the others' figures.
    An unknown mode is refused before any file. Which fit is closer here is the default Dr.Jit
    LLVM path's (on numpy float64 the refined film is farther, 9.9 against 5.1, and is left
    out, as test_a_film_the_extension_draws_worse_is_left_out_and_said_so checks)."""
    if not has_llvm():
        pytest.skip("the refined film is the closer one on the Dr.Jit LLVM path's fits")
    src = _source(eta=0.3, kappa=3.0, kd=[0.0, 0.0, 0.0])  # the film on a metal
    table = sample_material(src, theta_i=(0.0, 20.0, 40.0, 60.0), step=2.0)
    one = export_to(src, "gltf", tmp_path / "one.gltf", table=table)
    res = export_to(src, "gltf", tmp_path / "fit.gltf", table=table, film="fitted")
    note = res.limitation()
    ext = json.loads(res.path.read_text())["materials"][0]["extensions"]
    d = ext["KHR_materials_iridescence"]["iridescenceThicknessMaximum"]
    assert "fitted: " in note and "gonio's film: thickness 400 nm, index 1.6" in note, note
    assert 320.0 <= d <= 500.0 and d != 400.0  # within the search range, moved from gonio's
    worst = (max(one.de00.values()), max(res.de00.values()))
    print(f"\nmetal film, ΔE00 max: one to one {worst[0]:.1f}, fitted {worst[1]:.1f}")
    assert max(res.de00.values()) < max(one.de00.values()) - 0.5, note  # measured 4.8 -> 1.0
    with pytest.raises(GonioError, match="film 'loose'"):
        export_to(src, "gltf", tmp_path / "x.gltf", table=table, film="loose")
    assert not (tmp_path / "x.gltf").exists()


def test_cli_film_option_is_checked(tmp_path: Path) -> None:
    from typer.testing import CliRunner

    from gonio.cli.main import app

    src, out = tmp_path / "film.json", tmp_path / "film.gltf"
    _source(eta=1.5, kappa=0.0, kd=[0.05, 0.05, 0.05]).save(src)
    res = CliRunner().invoke(
        app, ["export", str(src), "--to", "gltf", "-o", str(out), "--film", "x"]
    )
    assert res.exit_code == 2 and "one-to-one, fitted" in res.output and not out.exists()


def test_a_spread_film_is_exported_at_its_mean_thickness_and_says_the_spread_is_not_held(
    tmp_path: Path,
) -> None:
    """``thin_film_spread``: OpenPBR gets the film at its mean thickness (it holds one), scored
    as drawn; the note names the spread left out, and an unspread film's note does not."""
    src = Material(
        get_model("thin_film_spread"),
        {**FILM, "eta": 1.5, "kappa": 0.0, "kd": [0.05] * 3, "spread": 0.2},
        name="spread film",
        channels="srgb_linear",
    )
    table = sample_material(src, theta_i=(0.0, 20.0, 40.0, 60.0), step=2.0)
    from gonio.export.openpbr import read_inputs

    res = export_to(src, "openpbr", tmp_path / "f.mtlx", table=table)
    assert res.material.model.name == "openpbr_surface_film"  # measured: 1.4 against 3.1
    assert "thickness spread ±20 % is not held (written: its mean thickness)" in res.limitation()
    assert read_inputs(res.path)[0]["thin_film_thickness"] == pytest.approx(0.4, rel=1e-6)
    from gonio.export.thin_film import thin_film_of

    plain = _source(eta=1.5, kappa=0.0, kd=[0.05] * 3)
    assert thin_film_of("thin_film", plain.params).spread_note() == ""
