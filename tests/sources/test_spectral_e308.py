"""ASTM E308 weights (Eq. SP.2): against the published tables (E308-90 Tables 5.19 and 5.1,
``data/``), against the 1 nm sum of analytic spectra (independent of colour-science's weights)
and against colour-science's own ``sd_to_XYZ(method="ASTM E308")``."""

from __future__ import annotations

from pathlib import Path

import colour
import numpy as np
import pytest

from gonio.sources.spectral_e308 import e308_step
from gonio.sources.spectral_rgb import channel_weights

OBSERVER = "CIE 1964 10 Degree Standard Observer"


def spectrum(nm: np.ndarray, k: int) -> np.ndarray:
    """Smooth reflectances, flat beyond 420-680 nm (so holding the ends is exact there): a
    Gaussian bump, a dip, and a red edge."""
    nm = np.asarray(nm, dtype=np.float64)
    if k == 0:
        return 0.1 + 0.6 * np.exp(-0.5 * ((nm - 540.0) / 22.0) ** 2)
    if k == 1:
        return 0.7 - 0.5 * np.exp(-0.5 * ((nm - 480.0) / 25.0) ** 2)
    return 0.08 + 0.75 / (1.0 + np.exp(-(nm - 600.0) / 12.0))


def lab_1nm(beta: np.ndarray, nm: np.ndarray, illuminant: str) -> tuple[np.ndarray, np.ndarray]:
    """CIELAB by the 1 nm sum over 360-780 nm of beta x E x CMF (E interpolated linearly)."""
    ill = colour.SDS_ILLUMINANTS[illuminant].copy()
    ill.interpolator = colour.LinearInterpolator
    w = np.asarray(colour.MSDS_CMFS[OBSERVER][nm]) * np.asarray(ill[nm])[:, None]
    white = w.sum(axis=0) / w[:, 1].sum()
    return colour.XYZ_to_Lab(beta @ w / w[:, 1].sum(), colour.XYZ_to_xy(white)), white


def lab_of(xyz: np.ndarray, white: np.ndarray) -> np.ndarray:
    return colour.XYZ_to_Lab(xyz, colour.XYZ_to_xy(white))


@pytest.mark.parametrize("illuminant", ["D65", "FL11"])
def test_e308_at_10_nm_is_the_1_nm_integral_where_the_rectangle_rule_is_not(
    illuminant: str,
) -> None:
    """10 nm data on 400-700 nm: E308's weights give the 1 nm integral's colour within
    ΔE00 0.1 under D65 and under the line illuminant FL11, where the rectangle rule on the
    same samples (hand sum) misses by more than 1."""
    nm, wl = np.arange(360.0, 781.0), np.arange(400.0, 701.0, 10.0)
    w, info = channel_weights(wl, illuminant=illuminant, space="xyz", observer="10")
    assert info["integration"] == "ASTM E308 (E2022 weights at 10 nm)"
    white = np.asarray(info["white_xyz"])
    ill = colour.SDS_ILLUMINANTS[illuminant].copy()
    ill.interpolator = colour.LinearInterpolator
    rect = np.asarray(colour.MSDS_CMFS[OBSERVER][wl]) * np.asarray(ill[wl])[:, None]
    worst_e308 = worst_rect = 0.0
    for k in range(3):
        truth, white_1nm = lab_1nm(spectrum(nm, k), nm, illuminant)
        np.testing.assert_allclose(white, white_1nm, rtol=2e-3)
        got = lab_of(spectrum(wl, k) @ w * white, white)
        rule_white = rect.sum(axis=0) / rect[:, 1].sum()
        rule = lab_of(spectrum(wl, k) @ rect / rect[:, 1].sum(), rule_white)
        worst_e308 = max(worst_e308, float(colour.delta_E(truth, got, method="CIE 2000")))
        worst_rect = max(worst_rect, float(colour.delta_E(truth, rule, method="CIE 2000")))
    assert worst_e308 < 0.1
    if illuminant == "FL11":
        assert worst_rect > 1.0


def test_5_nm_data_are_the_direct_sum_with_held_ends_as_colour_science_does() -> None:
    """E308 sums 5 nm data directly (its "omission" method); the range beyond the data is
    held at the end values, as colour-science's ``sd_to_XYZ(method="ASTM E308")`` holds it."""
    wl = np.arange(400.0, 701.0, 5.0)
    w, info = channel_weights(wl, illuminant="D65", space="xyz", observer="10")
    assert info["integration"] == "ASTM E308 (direct sum at 5 nm)"
    beta = spectrum(wl, 2)
    cmfs = colour.MSDS_CMFS[OBSERVER]
    ill = colour.SDS_ILLUMINANTS["D65"]
    want = colour.sd_to_XYZ(colour.SpectralDistribution(beta, wl), cmfs, ill, method="ASTM E308")
    white = colour.sd_to_XYZ(colour.sd_ones(), cmfs, ill, method="ASTM E308")
    np.testing.assert_allclose(beta @ w * np.asarray(info["white_xyz"]), want / white[1], rtol=1e-9)


@pytest.mark.parametrize(
    ("wl", "step"),
    [
        (np.arange(390.0, 731.0, 10.0), 10),
        (np.arange(380.0, 781.0, 20.0), 20),
        (np.arange(395.0, 726.0, 10.0), 10),
        (np.arange(400.5, 701.0, 10.0), None),  # not whole nanometres
        (np.arange(400.0, 451.0, 2.5), None),  # a step off the whole nanometre
        (np.array([400.0, 410.0, 420.0]), None),  # too few for E2022's cubic
    ],
)
def test_which_grids_e308_weights(wl: np.ndarray, step: int | None) -> None:
    assert e308_step(wl) == step
    _, info = channel_weights(wl, illuminant="D65", space="xyz")
    assert info["integration"].startswith("ASTM E308" if step else "rectangle rule")


DATA = Path(__file__).parent / "data"  # published tables; provenance in data/PROVENANCE.md
HALF_DIGIT = 5e-4  #: the tables print 3 decimals: a correct weight is within half a unit


def published_table(name: str) -> tuple[np.ndarray, np.ndarray]:
    """``(nm, W (L, 3))`` of a fixture CSV (``#`` comment lines, then ``nm,X,Y,Z``)."""
    rows = [r for r in (DATA / name).read_text().splitlines() if not r.startswith("#")]
    assert rows[0] == "nm,X,Y,Z"
    t = np.array([[float(v) for v in r.split(",")] for r in rows[1:]])
    return t[:, 0], t[:, 1:]


def table_weights(nm: np.ndarray, illuminant: str, observer: str) -> np.ndarray:
    """gonio's weights on ``nm`` scaled like E308's tables (the Y column sums to 100)."""
    w, info = channel_weights(nm, illuminant=illuminant, space="xyz", observer=observer)
    assert info["integration"] == "ASTM E308 (E2022 weights at 10 nm)"
    return w * np.asarray(info["white_xyz"]) * 100.0


def test_e308_weights_are_the_published_table_5_19_d65_10_deg() -> None:
    """ASTM E308-90 Table 5.19 (D65, CIE 1964 10°, 10 nm, 360-780 nm): every one of the 129
    weights within half a unit of its third decimal, once the copy's one transcription slip
    (630 nm Y printed 2.072; the column sums to 100.030 with it, 100.000 with 2.042) is
    corrected. D65 is interpolated linearly from colour-science's 5 nm table; the CIE 1 nm D65
    table (ISO/CIE 10526) moves these weights by at most 2e-5, so this bound holds either way."""
    nm, table = published_table("astm_e308_table5_19_d65_10.csv")
    np.testing.assert_array_equal(nm, np.arange(360.0, 781.0, 10.0))
    assert table[:, 1].sum() == pytest.approx(100.030, abs=1e-9)
    table[nm == 630.0, 1] = 2.042
    assert table[:, 1].sum() == pytest.approx(100.000, abs=1e-9)
    got = table_weights(nm, "D65", "10")
    np.testing.assert_allclose(got, table, rtol=0, atol=HALF_DIGIT)
    # the white (1 nm sum) is 94.8109, 100, 107.3048: Z 0.0008 (7 ppm) over E308's printed
    # 107.304, which neither the illuminant's interpolation (2e-5) nor 830 nm ends (1e-4) explain
    np.testing.assert_allclose(got.sum(axis=0), [94.811, 100.0, 107.304], rtol=0, atol=1e-3)


def test_e308_weights_are_the_published_table_5_1_a_2_deg_but_two_entries() -> None:
    """ASTM E308-90 Table 5.1 (A, CIE 1931 2°, 10 nm): 127 of the 129 weights within half a
    unit of the third decimal; X at 650 nm (printed 4.343) and at 780 nm (0.001) are off by
    the amounts pinned here, which neither A's formula vs table, nor folding 785-830 nm into
    780 nm (it gives 0.0018 there), explains (data/PROVENANCE.md, errata)."""
    nm, table = published_table("astm_e308_table5_1_a_2.csv")
    got = table_weights(nm, "A", "2")
    off = np.abs(got - table)
    odd = np.zeros_like(off, dtype=bool)
    odd[nm == 650.0, 0] = odd[nm == 780.0, 0] = True
    assert np.all(off[~odd] <= HALF_DIGIT)
    np.testing.assert_allclose((got - table)[odd], [0.0022, -0.0006], atol=1e-4)
    np.testing.assert_allclose(got.sum(axis=0), [109.850, 100.0, 35.585], rtol=0, atol=HALF_DIGIT)
