"""GCMS spectral radiance factor -> sample table (gonio.sources.spectral, `gonio gcms`).

Known answers are computed here independently of the module: camera RGB by a hand-written
rectangle sum over the raw shipped JSON curves and CIE illuminant A from its defining formula;
XYZ / sRGB through colour-science's own sd_to_XYZ and XYZ_to_RGB.
"""

from __future__ import annotations

import json
import math
from importlib import resources
from pathlib import Path

import colour
import numpy as np
import pytest
from typer.testing import CliRunner

from gonio.cli.main import app
from gonio.errors import GonioError
from gonio.material import Material
from gonio.models import get_model
from gonio.samples import read_table
from gonio.sources.spectral import (
    PAPER_WAVELENGTHS,
    GoniochromaticSpectrum,
    SpectralSampleTable,
    channel_weights,
    read_gcms_csv,
    read_spectral_table,
    synthetic_gcms,
    upsample_rgb,
)

runner = CliRunner()
WL = list(range(390, 731, 10))


# ---------------------------------------------------------------------- independent helpers
def raw_d200() -> dict[float, list[float]]:
    """The shipped D200 JSON, read with nothing but json."""
    ref = resources.files("gonio.data") / "camera" / "nikon_d200_380_780_5.json"
    doc = json.loads(ref.read_text(encoding="utf-8"))
    return {float(k): v for k, v in doc["spectral_data"]["data"]["main"].items()}


def cie_a(lam_nm: float) -> float:
    """CIE standard illuminant A, CIE 15 defining formula (c2 = 1.435e-2 m K, T = 2848 K)."""
    c2 = 1.435e7  # nm K
    return (
        100.0
        * (560.0 / lam_nm) ** 5
        * ((math.exp(c2 / (2848.0 * 560.0)) - 1.0) / (math.exp(c2 / (2848.0 * lam_nm)) - 1.0))
    )


def hand_camera_fr(wls: list[float], beta: list[float]) -> list[float]:
    """sum(beta S E) / sum(S E) / pi by plain loops; S linearly interpolated between 5 nm rows."""
    raw = raw_d200()
    out = []
    for c in range(3):
        num = den = 0.0
        for lam, b in zip(wls, beta, strict=True):
            lo = 380.0 + 5.0 * math.floor((lam - 380.0) / 5.0)
            t = (lam - lo) / 5.0
            s = raw[lo][c] if t == 0 else (1 - t) * raw[lo][c] + t * raw[lo + 5.0][c]
            num += b * s * cie_a(lam)
            den += s * cie_a(lam)
        out.append(num / den / math.pi)
    return out


def colour_e308_camera_fr(wls: list[float], beta: list[float]) -> np.ndarray:
    """fr of the D200 under A by colour-science's ASTM E308 (``sd_to_XYZ``), its curves read
    with json and interpolated linearly to 1 nm, A from the hand formula: Eq. SP.2."""
    raw = raw_d200()
    nm = np.arange(380.0, 781.0)
    keys = np.array(sorted(raw))
    curves = np.stack([np.interp(nm, keys, [raw[k][c] for k in keys]) for c in range(3)], 1)
    cam = colour.MultiSpectralDistributions(curves, nm)
    light = colour.SpectralDistribution(np.array([cie_a(w) for w in nm]), nm)

    def e308(values: list[float]) -> np.ndarray:
        sd = colour.SpectralDistribution(np.asarray(values, dtype=float), np.asarray(wls, float))
        return colour.sd_to_XYZ(sd, cam, light, method="ASTM E308")

    return e308(beta) / e308([1.0] * len(wls)) / math.pi


def write_wide(path: Path, rows: list[tuple[float, float, list[float]]], wls=WL, fmt="{}"):
    lines = ["theta_i,theta_r," + ",".join(fmt.format(w) for w in wls)]
    lines += [f"{a},{b}," + ",".join(repr(v) for v in beta) for a, b, beta in rows]
    path.write_text("\n".join(lines) + "\n")
    return path


def gaussian(wls, mu=560.0, sigma=30.0, base=0.1, amp=0.7):
    return [base + amp * math.exp(-0.5 * ((w - mu) / sigma) ** 2) for w in wls]


# ---------------------------------------------------------------------- normalisation
@pytest.mark.parametrize("space", ["camera", "xyz", "srgb"])
@pytest.mark.parametrize("illuminant", ["A", "D65", "E"])
def test_perfect_diffuser_is_one_over_pi(space: str, illuminant: str) -> None:
    t = SpectralSampleTable([0, 20, -40], [10, -30, 60], PAPER_WAVELENGTHS, np.ones((3, 35)))
    rgb = t.to_rgb(space=space, illuminant=illuminant).rgb
    np.testing.assert_allclose(rgb, 1 / np.pi, rtol=1e-12)
    grey = SpectralSampleTable([0], [10], PAPER_WAVELENGTHS, np.full((1, 35), 0.37))
    np.testing.assert_allclose(grey.to_rgb(space=space, illuminant=illuminant).rgb, 0.37 / np.pi)


def test_perfect_diffuser_with_a_csv_camera(tmp_path: Path) -> None:
    cam = tmp_path / "cam.csv"
    cam.write_text("wavelength,r,g,b\n380,0,0,1\n550,0,1,0.2\n780,1,0.1,0\n")
    t = SpectralSampleTable([0], [10], PAPER_WAVELENGTHS, np.ones((1, 35)))
    np.testing.assert_allclose(t.to_rgb(camera=cam).rgb, 1 / np.pi, rtol=1e-12)


# ---------------------------------------------------------------------- known spectra
@pytest.mark.parametrize(
    "wls",
    [WL, list(range(400, 701, 5)), [392.5 + 10 * k for k in range(34)]],
    ids=["390-730/10", "400-700/5", "off-grid"],
)
def test_camera_rgb_of_a_gaussian_matches_a_hand_sum(wls: list[float]) -> None:
    """Whole-nm uniform grids: ASTM E308 (colour-science's); off the grid: the rectangle rule
    (the hand sum)."""
    beta = gaussian(wls)
    t = SpectralSampleTable([30], [20], wls, [beta]).to_rgb()
    got = t.rgb[0]
    off_grid = wls[0] % 1 != 0
    want = hand_camera_fr(wls, beta) if off_grid else colour_e308_camera_fr(wls, beta)
    np.testing.assert_allclose(got, want, rtol=1e-9)
    assert t.meta["integration"].startswith("rectangle" if off_grid else "ASTM E308")
    # a green Gaussian is greener than grey through the D200: a sanity check on channel order
    assert got[1] > got[0] and got[1] > got[2]


def test_camera_rgb_of_a_step_matches_a_hand_sum() -> None:
    beta = [0.05 if w < 600 else 0.8 for w in WL]
    got = SpectralSampleTable([0], [-45], WL, [beta]).to_rgb().rgb[0]
    want = colour_e308_camera_fr(WL, beta)
    np.testing.assert_allclose(got, want, rtol=1e-9)
    assert want[0] > 3 * want[2]  # red step: R >> B


def _linear_1nm(sd: colour.SpectralDistribution, lo: int, hi: int) -> colour.SpectralDistribution:
    """An illuminant at 1 nm interpolated linearly, as gonio does (colour's default: Sprague)."""
    sd = sd.copy()
    sd.interpolator = colour.LinearInterpolator
    nm = np.arange(lo, hi + 1.0)
    return colour.SpectralDistribution(sd[nm], nm)


def test_xyz_matches_colour_sd_to_xyz_by_astm_e308() -> None:
    """Uniform whole-nm data are integrated by ASTM E308 (Eq. SP.2), as colour-science's
    ``sd_to_XYZ(method="ASTM E308")`` does given the same 1 nm illuminant."""
    shape = colour.SpectralShape(390, 730, 10)
    cmfs = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"]
    a = colour.sd_CIE_standard_illuminant_A(colour.SpectralShape(360, 830, 1))
    for name, ill in (("D65", _linear_1nm(colour.SDS_ILLUMINANTS["D65"], 360, 780)), ("A", a)):
        beta = np.array(gaussian(WL, mu=470.0, sigma=25.0))
        sample = colour.SpectralDistribution(beta, shape.wavelengths)
        white = colour.SpectralDistribution(np.ones(35), shape.wavelengths)
        xyz = colour.sd_to_XYZ(sample, cmfs, ill, method="ASTM E308")
        xyz_w = colour.sd_to_XYZ(white, cmfs, ill, method="ASTM E308")
        t = SpectralSampleTable([10], [10], WL, [beta]).to_rgb(space="xyz", illuminant=name)
        np.testing.assert_allclose(t.rgb[0], xyz / xyz_w / np.pi, rtol=1e-9)
        np.testing.assert_allclose(t.meta["white_xyz"], xyz_w / xyz_w[1], rtol=1e-9)
        assert t.meta["integration"] == "ASTM E308 (E2022 weights at 10 nm)"


@pytest.mark.parametrize("illuminant", ["D65", "A"])
def test_srgb_matches_colour_xyz_to_rgb(illuminant: str) -> None:
    """colour-science's ASTM E308 XYZ (Eq. SP.2, the same 1 nm illuminant), then its sRGB."""
    wavelengths = colour.SpectralShape(390, 730, 10).wavelengths
    cmfs = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"]
    ill = _linear_1nm(colour.SDS_ILLUMINANTS[illuminant], 360, 780)
    if illuminant == "A":
        ill = colour.sd_CIE_standard_illuminant_A(colour.SpectralShape(360, 780, 1))
    beta = np.array(gaussian(WL, mu=620.0, sigma=40.0, base=0.2, amp=0.5))
    sample = colour.SpectralDistribution(beta, wavelengths)
    xyz = colour.sd_to_XYZ(sample, cmfs, ill, method="ASTM E308")
    white = colour.SpectralDistribution(np.ones(35), wavelengths)
    xyz_w = colour.sd_to_XYZ(white, cmfs, ill, method="ASTM E308")
    xy_w = colour.XYZ_to_xy(xyz_w)

    def srgb(x: np.ndarray) -> np.ndarray:
        return colour.XYZ_to_RGB(x / 100, "sRGB", xy_w, chromatic_adaptation_transform="Bradford")

    want = srgb(xyz) / srgb(xyz_w) / np.pi
    t = SpectralSampleTable([10], [10], WL, [beta]).to_rgb(space="srgb", illuminant=illuminant)
    np.testing.assert_allclose(t.rgb[0], want, rtol=1e-9)
    assert t.channels == "srgb_linear"


def test_channel_weights_sum_to_one_and_camera_range_error(tmp_path: Path) -> None:
    for space in ("camera", "xyz", "srgb"):
        w, _ = channel_weights(PAPER_WAVELENGTHS, space=space)
        np.testing.assert_allclose(w.sum(axis=0), 1.0, rtol=1e-12)
    cam = tmp_path / "narrow.csv"
    cam.write_text("400,0,0,1\n550,0,1,0\n700,1,0,0\n")
    with pytest.raises(GonioError, match=r"narrow\.csv.*400-700 nm.*390-730 nm"):
        channel_weights(PAPER_WAVELENGTHS, camera=cam)
    with pytest.raises(GonioError, match="not one of"):
        channel_weights(PAPER_WAVELENGTHS, space="lab")
    with pytest.raises(GonioError, match="not a CIE illuminant"):
        channel_weights(PAPER_WAVELENGTHS, illuminant="sunset")


# ---------------------------------------------------------------------- formats
def test_wide_and_long_forms_give_identical_tables(tmp_path: Path, rng) -> None:
    geoms = [(0.0, -80.0), (0.0, 35.0), (-30.0, 10.0), (45.0, 45.0)]
    spectra = rng.random((len(geoms), len(WL)))
    wide = write_wide(
        tmp_path / "wide.csv",
        [(a, b, list(s)) for (a, b), s in zip(geoms, spectra, strict=True)],
        fmt="{}nm",
    )
    rows = [
        (a, b, w, s[k]) for (a, b), s in zip(geoms, spectra, strict=True) for k, w in enumerate(WL)
    ]
    order = rng.permutation(len(rows))  # wavelengths shuffled within each geometry
    order = sorted(order, key=lambda i: i // len(WL))
    lines = ["theta_i,theta_r,wavelength_nm,beta"]
    lines += [f"{rows[i][0]},{rows[i][1]},{rows[i][2]},{rows[i][3]!r}" for i in order]
    long = tmp_path / "long.csv"
    long.write_text("# a GCMS export\n" + "\n".join(lines) + "\n")
    a, b = read_gcms_csv(wide), read_gcms_csv(long)
    np.testing.assert_array_equal(a.beta, b.beta)
    np.testing.assert_array_equal(a.beta, spectra)
    np.testing.assert_array_equal(a.wavelengths, WL)
    ta, tb = a.to_rgb(), b.to_rgb()
    np.testing.assert_array_equal(ta.rgb, tb.rgb)
    np.testing.assert_array_equal(ta.wi, tb.wi)


def test_negative_theta_i_folds_into_the_sample_convention() -> None:
    t = SpectralSampleTable([-30, 30, 0], [10, -10, 20], WL, np.ones((3, 35))).to_rgb()
    np.testing.assert_allclose(t.theta_i, [30, 30, 0], atol=1e-9)
    np.testing.assert_allclose(t.theta_r, [-10, -10, 20], atol=1e-9)
    np.testing.assert_allclose(t.theta_l, [30, 30, 0])
    np.testing.assert_allclose(t.wi[0], [-0.5, 0, math.sqrt(3) / 2], atol=1e-12)
    np.testing.assert_array_equal(t.extra["gcms_theta_i"], [-30, 30, 0])
    assert t.meta["source"] == "gcms" and t.meta["camera"] == "nikon-d200"
    assert t.meta["illuminant"] == "A" and t.channels == "camera_rgb"


@pytest.mark.parametrize("suffix", [".csv", ".npz"])
def test_spectral_table_round_trip_is_exact(tmp_path: Path, suffix: str) -> None:
    t = synthetic_gcms(theta_i=[0, 40], noise=0.02, seed=3)
    back = read_spectral_table(t.write(tmp_path / f"s{suffix}"))
    np.testing.assert_array_equal(back.beta, t.beta)
    np.testing.assert_array_equal(back.theta_r, t.theta_r)
    assert back.meta["synthetic_model"]["name"] == "goniochromatic"


BAD = {
    "empty": ("", "empty file"),
    "header only": ("theta_i,theta_r,390,400\n", "no data rows"),
    "text cell": ("theta_i,theta_r,390,400\n0,10,0.5,abc\n", r"line 2, column 400: 'abc' is not"),
    "nan": ("theta_i,theta_r,390,400\n0,10,nan,0.5\n", "line 2, column 390.*not finite"),
    "empty cell": ("theta_i,theta_r,390,400\n0,10,,0.5\n", "line 2, column 390: empty"),
    "angle": ("theta_i,theta_r,390,400\n95,10,0.5,0.5\n", "line 2, column theta_i: 95 deg"),
    "gap": ("theta_i,theta_r,390,400,420\n0,10,1,1,1\n", "missing wavelength 410 nm"),
    "uneven": ("theta_i,theta_r,390,400,403\n0,10,1,1,1\n", "not evenly spaced"),
    "duplicate": ("theta_i,theta_r,390,400\n0,10,1,1\n5,5,1,1\n0,10,1,1\n", "line 4.*line 2"),
    "unknown col": ("theta_i,theta_r,390,colour\n0,10,1,1\n", "column 4 'colour'"),
    "no theta_r": ("theta_i,390,400\n0,1,1\n", "no theta_r column"),
    "inf": ("theta_i,theta_r,390,400\n0,10,1,-inf\n", "line 2, column 400.*not finite"),
    "fields": ("theta_i,theta_r,390,400\n0,10,1\n", "line 2 has 3 fields"),
    "long missing": (
        "theta_i,theta_r,wavelength_nm,beta\n0,10,390,1\n0,10,400,1\n5,5,390,1\n",
        r"theta_i 5, theta_r 5 \(from line 4\) has no value at 400 nm",
    ),
    "long extra": (
        "theta_i,theta_r,wavelength_nm,beta\n0,10,390,1\n0,10,400,1\n5,5,390,1\n5,5,400,1\n"
        "5,5,410,1\n",
        "has 410 nm, which theta_i 0, theta_r 10",
    ),
    "long repeat": (
        "theta_i,theta_r,wavelength_nm,beta\n0,10,390,1\n0,10,400,1\n0,10,390,1\n",
        "390 nm repeats line 2",
    ),
    "long wavelength": ("theta_i,theta_r,wavelength_nm,beta\n0,10,blue,1\n", "'blue' is not a"),
}


@pytest.mark.parametrize("name", list(BAD))
def test_bad_csv_names_file_and_place(tmp_path: Path, name: str) -> None:
    text, pattern = BAD[name]
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(GonioError, match=pattern) as err:
        read_gcms_csv(path)
    assert str(path) in str(err.value)


def test_binary_file_is_a_clear_error(tmp_path: Path) -> None:
    path = tmp_path / "x.csv"
    path.write_bytes(b"\xff\xfe\x00\x81garbage")
    with pytest.raises(GonioError, match="not a UTF-8 text file"):
        read_gcms_csv(path)


# ---------------------------------------------------------------------- synthetic data
def test_synthetic_peak_follows_the_thin_film_formula() -> None:
    m = GoniochromaticSpectrum()
    wl = np.arange(390.0, 731.0, 1.0)
    t = synthetic_gcms(m, theta_i=[0, 20, 40], theta_r=[-60, 0, 40, 80], wavelengths=wl)
    assert len(t) == 12 - 1  # (0, 0) is retro-reflection: not measurable
    for a, b, beta in zip(t.theta_i, t.theta_r, t.beta, strict=True):
        theta_d = math.radians(abs(a + b) / 2)
        peak = 640.0 * math.sqrt(1 - (math.sin(theta_d) / 1.45) ** 2)
        assert abs(wl[np.argmax(beta)] - peak) <= 0.5


def test_synthetic_specular_peak_is_ggx_by_hand() -> None:
    """At the mirror (40, 40) the neutral part of beta is pi * GGX fr, written out here."""
    m = GoniochromaticSpectrum()
    t = synthetic_gcms(m, theta_i=[40], theta_r=[40, -20])
    ti = math.radians(40.0)
    alpha, eta, c = m.alpha, m.eta, math.cos(ti)  # at the mirror theta_h = 0, theta_d = ti
    d = 1.0 / (math.pi * alpha**2)
    g = math.sqrt(eta**2 - 1 + c * c)
    f = 0.5 * (g - c) ** 2 / (g + c) ** 2 * (1 + ((c * (g + c) - 1) / (c * (g - c) + 1)) ** 2)
    lam = (-1 + math.sqrt(1 + alpha**2 * math.tan(ti) ** 2)) / 2
    fr_spec = d * f / (1 + 2 * lam) / (4 * c * c)
    mirror = t.beta[t.theta_r == 40][0]
    # far from the body's interference peak, beta = base + pi fr_spec
    assert mirror.min() == pytest.approx(m.base + math.pi * fr_spec, rel=1e-5)
    off = t.beta[t.theta_r == -20][0]
    assert mirror.min() > 3 * off.min()


def test_synthetic_default_grid_and_seed() -> None:
    a = synthetic_gcms(noise=0.01, seed=7)
    assert len(a) == 33 * 33 - 33 and a.beta.shape == (1056, 35)
    b = synthetic_gcms(noise=0.01, seed=7)
    c = synthetic_gcms(noise=0.01, seed=8)
    assert np.array_equal(a.beta, b.beta) and not np.array_equal(a.beta, c.beta)


def test_synthetic_from_a_material_round_trips_its_rgb() -> None:
    params = {"kd": (0.35, 0.25, 0.15), "ks": (0.8, 0.8, 0.8), "alpha": 0.15, "eta": 1.5}
    mat = Material(get_model("ggx"), params, name="warm-gloss", channels="camera_rgb")
    t = synthetic_gcms(mat, theta_i=[0, 30, 60])
    assert t.meta["upsampled"]["max_rel_rgb_error"] < 1e-9
    assert t.beta.min() >= 0
    rgb = t.to_rgb()
    np.testing.assert_allclose(rgb.rgb, mat.evaluate(rgb.wi, rgb.wo), rtol=1e-9)


def test_upsampling_grey_is_flat() -> None:
    beta, err = upsample_rgb([[0.2 / np.pi] * 3], PAPER_WAVELENGTHS)
    np.testing.assert_allclose(beta, 0.2, rtol=1e-10)
    assert err[0] < 1e-12


# ---------------------------------------------------------------------- CLI
def test_cli_converts_and_writes_both_tables(tmp_path: Path) -> None:
    src = synthetic_gcms(theta_i=[0, 30]).write(tmp_path / "g.csv")
    out, spec = tmp_path / "t.csv", tmp_path / "s.npz"
    r = runner.invoke(app, ["gcms", str(src), "-o", str(out), "--space", "xyz",
                            "--spectral-out", str(spec)])  # fmt: skip
    assert r.exit_code == 0, r.output
    table = read_table(out)
    assert table.channels == "xyz" and table.meta["source"] == "gcms" and len(table) == 64
    np.testing.assert_array_equal(read_spectral_table(spec).beta, read_gcms_csv(src).beta)


@pytest.mark.parametrize(
    "args",
    [
        ["--camera", "{narrow}"],
        ["--space", "lab"],
        ["--illuminant", "sunset"],
        ["--spectral-out", "{tmp}/missing/s.npz"],
    ],
)
def test_cli_bad_options_exit_2_without_output(tmp_path: Path, args: list[str]) -> None:
    src = synthetic_gcms(theta_i=[0]).write(tmp_path / "g.csv")
    narrow = tmp_path / "narrow.csv"
    narrow.write_text("400,0,0,1\n550,0,1,0\n700,1,0,0\n")
    args = [a.format(narrow=narrow, tmp=tmp_path) for a in args]
    out = tmp_path / "t.csv"
    r = runner.invoke(app, ["gcms", str(src), "-o", str(out), *args])
    assert r.exit_code == 2, r.output
    assert "gonio: error:" in r.output and len(r.output.strip().splitlines()) <= 2
    assert not out.exists() and not (tmp_path / "t.csv.meta.json").exists()


@pytest.mark.parametrize("name", ["gap", "text cell", "angle", "long missing"])
def test_cli_bad_csv_exit_2_without_output(tmp_path: Path, name: str) -> None:
    src = tmp_path / "bad.csv"
    src.write_text(BAD[name][0])
    out, spec = tmp_path / "t.csv", tmp_path / "s.csv"
    r = runner.invoke(app, ["gcms", str(src), "-o", str(out), "--spectral-out", str(spec)])
    assert r.exit_code == 2
    assert "bad.csv" in r.output
    assert not out.exists() and not spec.exists()


# ---------------------------------------------------------------------- the example file
EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def test_example_file_is_what_its_script_makes(tmp_path: Path) -> None:
    import importlib.util

    spec = importlib.util.spec_from_file_location("make_gcms", EXAMPLES / "make_gcms_example.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    fresh = read_gcms_csv(module.make(tmp_path / "g.csv"))
    shipped = read_gcms_csv(EXAMPLES / "gcms_example.csv")
    np.testing.assert_array_equal(fresh.beta, shipped.beta)
    assert len(shipped) == 5 * 33 - 5 and shipped.wavelengths.size == 35
    rgb = shipped.to_rgb()
    # goniochromatic: the camera's R/G ratio changes by a large factor across the sweeps
    ratio = rgb.rgb[:, 0] / rgb.rgb[:, 1]
    assert ratio.max() / ratio.min() > 3


def test_sensitivities_object_and_bad_npz(tmp_path: Path) -> None:
    from gonio.sources.spectral import Sensitivities, load_camera

    flat = Sensitivities("flat", np.array([300.0, 900.0]), np.ones((2, 3)))
    assert load_camera(flat) is flat
    off = [w + 0.5 for w in WL]  # off the whole-nm grid: the rectangle rule (Eq. SP.1)
    t = SpectralSampleTable([0], [10], off, [gaussian(off)])
    # flat sensitivities under illuminant E: every channel is the plain mean of beta / pi
    rgb = t.to_rgb(camera=flat, illuminant="E").rgb[0]
    np.testing.assert_allclose(rgb, np.mean(gaussian(off)) / np.pi, rtol=1e-12)
    bad = tmp_path / "bad.npz"
    np.savez(bad, theta_i=np.array(["a"]), theta_r=[0.0], wavelengths=[400.0, 410.0], beta=[[1, 1]])
    with pytest.raises(GonioError, match=r"bad\.npz"):
        read_spectral_table(bad)
    (tmp_path / "junk.npz").write_bytes(b"PK\x03\x04junk")
    with pytest.raises(GonioError, match=r"junk\.npz"):
        read_spectral_table(tmp_path / "junk.npz")


def test_slightly_negative_beta_is_kept_with_one_warning(tmp_path: Path, caplog) -> None:
    """A dark-subtracted export: beta = -1e-5 is read (it used to fail) and counted once; the
    camera-RGB table keeps the sign, M1 uses the sample and M2 leaves it out."""
    from gonio.metrics import Target

    path = tmp_path / "dark.csv"
    rows = [f"{ti},{tr}," + ",".join(["0.5"] * 41) for ti in (0, 20) for tr in (10, 30, 50)]
    rows.append("40,40," + ",".join(["-1e-05"] * 41))
    path.write_text("theta_i,theta_r," + ",".join(str(w) for w in range(380, 790, 10)) + "\n")
    path.write_text(path.read_text() + "\n".join(rows) + "\n")
    with caplog.at_level("WARNING", logger="gonio"):
        spectral = read_gcms_csv(path)
    notes = [r.getMessage() for r in caplog.records if "negative beta" in r.getMessage()]
    assert len(notes) == 1 and "41 negative beta value(s) (min -1e-05)" in notes[0]
    table = spectral.to_rgb()
    assert (table.rgb[-1] < 0).all() and (table.rgb[:-1] > 0).all()
    assert len(Target.build("m1", table.rgb, table.cos_i)) == 7
    assert len(Target.build("m2", table.rgb, table.cos_i)) == 6


def test_a_line_illuminant_between_the_data_points_is_flagged(
    caplog: pytest.LogCaptureFixture,
) -> None:
    """The rectangle rule on 10 nm data samples FL11 at its lines' feet: its white is 20 %
    off in Z (colour-science's ASTM E308 integral: 0.656, the rule: 0.521). Whole-nm 10 nm
    data are weighted by E308 (Eq. SP.2), whose white is right, so only grids E308 cannot
    weight (off the whole nanometre) are flagged; smooth illuminants and 1 nm data never are."""
    import logging

    from gonio.backend import _WARNED
    from gonio.sources.spectral_rgb import channel_weights

    _WARNED.clear()
    wl10 = np.arange(400.0, 701.0, 10.0)
    cmfs = colour.MSDS_CMFS["CIE 1964 10 Degree Standard Observer"]
    e308 = colour.sd_to_XYZ(colour.sd_ones(), cmfs, colour.SDS_ILLUMINANTS["FL11"])
    with caplog.at_level(logging.WARNING, logger="gonio"):
        for ill in ("D65", "A", "D50"):
            channel_weights(wl10 + 0.5, illuminant=ill, space="xyz", observer="10")
        _, info = channel_weights(wl10, illuminant="FL11", space="xyz", observer="10")
        assert "finer than the data" not in caplog.text
        assert abs(info["white_xyz"][2] / (e308[2] / e308[1]) - 1.0) < 1e-3
        _, info = channel_weights(wl10 + 0.5, illuminant="FL11", space="xyz", observer="10")
        assert "illuminant FL11: its spectrum has structure finer than the data's 10 nm" in (
            caplog.text
        )
    assert abs(info["white_xyz"][2] / (e308[2] / e308[1]) - 1.0) > 0.1  # what it flags
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="gonio"):
        channel_weights(np.arange(400.0, 701.0, 1.0), illuminant="FL11", space="xyz")
    assert "finer than the data" not in caplog.text
