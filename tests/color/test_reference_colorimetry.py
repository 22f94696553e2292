"""gonio's colorimetry against published data and colour-science as independent references."""

import numpy as np
import pytest

from gonio.color import delta_e00, lab_differences, xyz_to_lab
from gonio.color.characterisation import spectral_xyz
from gonio.color.colorimetry import color_space
from gonio.errors import GonioError
from gonio.sources.spectral import observer_name

# Sharma, Wu, Dalal (2005), "The CIEDE2000 color-difference formula: implementation notes,
# supplementary test data, and mathematical observations", Color Res. Appl. 30(1), Table 1:
# L1, a1, b1, L2, a2, b2, ΔE00 (the 34 published pairs, typed from the paper).
SHARMA_2005 = np.array(
    [
        [50.0000, 2.6772, -79.7751, 50.0000, 0.0000, -82.7485, 2.0425],
        [50.0000, 3.1571, -77.2803, 50.0000, 0.0000, -82.7485, 2.8615],
        [50.0000, 2.8361, -74.0200, 50.0000, 0.0000, -82.7485, 3.4412],
        [50.0000, -1.3802, -84.2814, 50.0000, 0.0000, -82.7485, 1.0000],
        [50.0000, -1.1848, -84.8006, 50.0000, 0.0000, -82.7485, 1.0000],
        [50.0000, -0.9009, -85.5211, 50.0000, 0.0000, -82.7485, 1.0000],
        [50.0000, 0.0000, 0.0000, 50.0000, -1.0000, 2.0000, 2.3669],
        [50.0000, -1.0000, 2.0000, 50.0000, 0.0000, 0.0000, 2.3669],
        [50.0000, 2.4900, -0.0010, 50.0000, -2.4900, 0.0009, 7.1792],
        [50.0000, 2.4900, -0.0010, 50.0000, -2.4900, 0.0010, 7.1792],
        [50.0000, 2.4900, -0.0010, 50.0000, -2.4900, 0.0011, 7.2195],
        [50.0000, 2.4900, -0.0010, 50.0000, -2.4900, 0.0012, 7.2195],
        [50.0000, -0.0010, 2.4900, 50.0000, 0.0009, -2.4900, 4.8045],
        [50.0000, -0.0010, 2.4900, 50.0000, 0.0010, -2.4900, 4.8045],
        [50.0000, -0.0010, 2.4900, 50.0000, 0.0011, -2.4900, 4.7461],
        [50.0000, 2.5000, 0.0000, 50.0000, 0.0000, -2.5000, 4.3065],
        [50.0000, 2.5000, 0.0000, 73.0000, 25.0000, -18.0000, 27.1492],
        [50.0000, 2.5000, 0.0000, 61.0000, -5.0000, 29.0000, 22.8977],
        [50.0000, 2.5000, 0.0000, 56.0000, -27.0000, -3.0000, 31.9030],
        [50.0000, 2.5000, 0.0000, 58.0000, 24.0000, 15.0000, 19.4535],
        [50.0000, 2.5000, 0.0000, 50.0000, 3.1736, 0.5854, 1.0000],
        [50.0000, 2.5000, 0.0000, 50.0000, 3.2972, 0.0000, 1.0000],
        [50.0000, 2.5000, 0.0000, 50.0000, 1.8634, 0.5757, 1.0000],
        [50.0000, 2.5000, 0.0000, 50.0000, 3.2592, 0.3350, 1.0000],
        [60.2574, -34.0099, 36.2677, 60.4626, -34.1751, 39.4387, 1.2644],
        [63.0109, -31.0961, -5.8663, 62.8187, -29.7946, -4.0864, 1.2630],
        [61.2901, 3.7196, -5.3901, 61.4292, 2.2480, -4.9620, 1.8731],
        [35.0831, -44.1164, 3.7933, 35.0232, -40.0716, 1.5901, 1.8645],
        [22.7233, 20.0904, -46.6940, 23.0331, 14.9730, -42.5619, 2.0373],
        [36.4612, 47.8580, 18.3852, 36.2715, 50.5065, 21.2231, 1.4146],
        [90.8027, -2.0831, 1.4410, 91.1528, -1.6435, 0.0447, 1.4441],
        [90.9257, -0.5406, -0.9208, 88.6381, -0.8985, -0.7239, 1.5381],
        [6.7747, -0.2908, -2.4247, 5.8714, -0.0985, -2.2286, 0.6377],
        [2.0776, 0.0795, -1.1350, 0.9033, -0.0636, -0.5514, 0.9082],
    ]
)


def test_ciede2000_sharma_2005_pairs():
    assert SHARMA_2005.shape == (34, 7)
    got = delta_e00(SHARMA_2005[:, :3], SHARMA_2005[:, 3:6])
    np.testing.assert_allclose(got, SHARMA_2005[:, 6], atol=5e-5)
    # symmetric, and the components agree with the same routine
    np.testing.assert_allclose(delta_e00(SHARMA_2005[:, 3:6], SHARMA_2005[:, :3]), got)
    np.testing.assert_allclose(
        lab_differences(SHARMA_2005[:, :3], SHARMA_2005[:, 3:6])["dE00"], got
    )


def test_xyz_to_lab_against_colour_and_cie_formula():
    import colour

    rng = np.random.default_rng(5)
    xyz = rng.uniform(0.001, 1.2, (100, 3))
    white = np.array([0.95047, 1.0, 1.08883])
    lab = xyz_to_lab(xyz, white)
    ref = colour.XYZ_to_Lab(xyz, colour.XYZ_to_xy(white))
    np.testing.assert_allclose(lab, ref, atol=1e-10)
    # the CIE 15 closed form above the linear segment
    f = np.cbrt(xyz / white)
    big = np.all(xyz / white > (6 / 29) ** 3, axis=1)
    closed = np.stack([116 * f[:, 1] - 16, 500 * (f[:, 0] - f[:, 1]), 200 * (f[:, 1] - f[:, 2])], 1)
    np.testing.assert_allclose(lab[big], closed[big], atol=1e-9)


@pytest.mark.parametrize("observer", ["2", "10"])
def test_spectral_xyz_matches_colour_astm_e308(observer):
    """5 nm data: ASTM E308's direct sum, the 360-375 nm below the data held at 380 nm (Eq.
    SP.2), as colour-science's ``sd_to_XYZ(method="ASTM E308")``."""
    import colour

    wl = np.arange(380.0, 781.0, 5.0)
    refl = 0.2 + 0.6 * np.exp(-0.5 * ((wl - 560.0) / 40.0) ** 2)
    xyz, white, name = spectral_xyz(wl, refl[None], "D65", observer)
    cmfs = colour.MSDS_CMFS[observer_name(observer)]
    ill = colour.SDS_ILLUMINANTS["D65"]
    sd = colour.SpectralDistribution(refl, wl)
    ref = colour.sd_to_XYZ(sd, cmfs, ill, method="ASTM E308") / 100.0
    ones = colour.SpectralDistribution(np.ones_like(wl), wl)
    ref_white = colour.sd_to_XYZ(ones, cmfs, ill, method="ASTM E308") / 100.0
    np.testing.assert_allclose(xyz[0], ref, rtol=1e-9)
    np.testing.assert_allclose(white, ref_white, rtol=1e-9)
    assert name == observer_name(observer)


def test_unknown_observer_and_space():
    with pytest.raises(GonioError, match="observer"):
        observer_name("7")
    with pytest.raises(GonioError, match="unknown channel space"):
        color_space("cmyk")


def _random_lab_pairs(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Pairs over the whole gamut and near-neutral ones (where the hue arcs wrap)."""
    rng = np.random.default_rng(seed)
    ref = np.column_stack(
        [rng.uniform(0, 110, n), rng.uniform(-90, 90, n), rng.uniform(-90, 90, n)]
    )
    near = ref + rng.normal(0.0, 2.0, ref.shape)
    neutral = rng.normal(0.0, 0.5, (n, 3)) + np.array([50.0, 0.0, 0.0])
    return np.vstack([ref, ref, neutral]), np.vstack([near, neutral[::-1], neutral[::-1] * 1.01])


def test_ciede2000_matches_colour_science_at_the_reference_and_textile_weights():
    import colour

    ref, test = _random_lab_pairs(400, 11)
    np.testing.assert_allclose(
        delta_e00(ref, test), colour.delta_E(ref, test, method="CIE 2000"), rtol=1e-10, atol=1e-10
    )
    np.testing.assert_allclose(
        delta_e00(ref, test, (2.0, 1.0, 1.0)),
        colour.delta_E(ref, test, method="CIE 2000", textiles=True),
        rtol=1e-10,
        atol=1e-10,
    )


def test_ciede2000_weights_divide_their_own_term():
    ref, test = _random_lab_pairs(200, 12)
    base = delta_e00(ref, test)
    # every term of Eq. 22 is quadratic in 1/k: equal weights s scale ΔE00 by 1/s
    np.testing.assert_allclose(delta_e00(ref, test, (2.5, 2.5, 2.5)), base / 2.5, rtol=1e-12)
    # a pure lightness difference: ΔE00 = |ΔL| / (kL S_L), so kL = 2 halves it, kC and kH do not act
    grey = np.array([[40.0, 0.0, 0.0], [70.0, 10.0, -20.0]])
    lighter = grey + np.array([3.0, 0.0, 0.0])
    one = delta_e00(grey, lighter)
    np.testing.assert_allclose(delta_e00(grey, lighter, (2.0, 1.0, 1.0)), one / 2.0, rtol=1e-12)
    np.testing.assert_allclose(delta_e00(grey, lighter, (1.0, 3.0, 0.5)), one, rtol=1e-12)
    # a pure chroma difference (same hue, a' = a (1 + G) keeps it) answers to kC alone, a pure
    # hue difference (C' equal: a = 0) to kH alone; the RT term needs both, so it drops out
    chroma = (np.array([[50.0, 20.0, 0.0]]), np.array([[50.0, 26.0, 0.0]]))
    hue = (np.array([[50.0, 0.0, 20.0]]), np.array([[50.0, 0.0, -20.0]]))
    for pair, halved, kept in (
        (chroma, (1.0, 2.0, 1.0), (1.0, 1.0, 3.0)),
        (hue, (1.0, 1.0, 2.0), (1.0, 3.0, 1.0)),
    ):
        one = delta_e00(*pair)
        np.testing.assert_allclose(delta_e00(*pair, halved), one / 2.0, rtol=1e-12)
        np.testing.assert_allclose(delta_e00(*pair, kept), one, rtol=1e-12)
    # kL only shrinks the lightness share: never larger, equal where ΔL = 0
    w = delta_e00(ref, test, (2.0, 1.0, 1.0))
    assert np.all(w <= base + 1e-12) and np.any(w < base - 0.1)
    same_l = test.copy()
    same_l[:, 0] = ref[:, 0]
    np.testing.assert_allclose(delta_e00(ref, same_l, (2.0, 1.0, 1.0)), delta_e00(ref, same_l))
    d = lab_differences(ref, test, (2.0, 1.0, 1.0))
    np.testing.assert_allclose(d["dE00"], w)
    np.testing.assert_allclose(d["dL"], lab_differences(ref, test)["dL"])


@pytest.mark.parametrize(
    "weights", [(0.0, 1.0, 1.0), (1.0, -1.0, 1.0), (1.0, 1.0, np.nan), (1.0, 1.0)]
)
def test_ciede2000_refuses_weights_that_are_not_three_positive_numbers(weights):
    with pytest.raises(GonioError, match="kL:kC:kH"):
        delta_e00([[50.0, 0.0, 0.0]], [[51.0, 0.0, 0.0]], weights)
