"""Core colorimetry: geometry convention, XYZ -> Lab, ΔE00 components, flop index."""

import numpy as np
import pytest

from gonio.color import (
    GEOMETRY_SETS,
    AngleGeometry,
    color_space,
    flop_index,
    lab_differences,
    material_colors,
    parse_geometries,
)
from gonio.directions import in_plane_angles, in_plane_vectors
from gonio.errors import GonioError
from gonio.material import Material
from gonio.models import get_model


def test_geometry_matches_in_plane_convention():
    for g in GEOMETRY_SETS["astm-e2539"]:
        wi, wo = in_plane_vectors(g.theta_i, g.theta_r)
        np.testing.assert_allclose(np.ravel(wi), g.wi, atol=1e-15)
        np.testing.assert_allclose(np.ravel(wo), g.wo, atol=1e-15)
        ti, tr = in_plane_angles(g.wi[None], g.wo[None])
        assert ti[0] == pytest.approx(g.illumination_deg)
        assert tr[0] == pytest.approx(g.illumination_deg - g.aspecular_deg)
    mirror, retro = AngleGeometry(45, 0), AngleGeometry(45, 90)
    np.testing.assert_allclose(mirror.wo, mirror.wi * [-1, 1, 1], atol=1e-15)
    np.testing.assert_allclose(retro.wo, retro.wi, atol=1e-15)
    # aspecular is measured from the specular direction toward the illuminator
    g = AngleGeometry(45, 15)
    spec = mirror.wo
    assert np.degrees(np.arccos(spec @ g.wo)) == pytest.approx(15)
    assert np.degrees(np.arccos(g.wi @ g.wo)) == pytest.approx(90 - 15)


def test_parse_geometries():
    assert [g.name for g in parse_geometries("astm-e2194")] == [
        "45as-15",
        "45as15",
        "45as25",
        "45as45",
        "45as75",
        "45as110",
    ]
    assert [g.name for g in parse_geometries("45as15, 15AS-45")] == ["45as15", "15as-45"]
    for bad in ("astm-e9999", "45x15", "45as15,45as15", "95as10", "45as140", ""):
        with pytest.raises(GonioError):
            parse_geometries(bad)


def test_lab_white_and_components():
    s = color_space("srgb_linear")
    np.testing.assert_allclose(s.to_lab([1.0, 1.0, 1.0]), [100, 0, 0], atol=1e-9)
    # 18 % grey: L* = 116 * 0.18^(1/3) - 16
    assert s.to_lab([0.18] * 3)[0] == pytest.approx(116 * 0.18 ** (1 / 3) - 16)
    rng = np.random.default_rng(3)
    a, b = rng.uniform([20, -60, -60], [90, 60, 60], (2, 200, 3))
    d = lab_differences(a, b)
    de_ab = np.linalg.norm(b - a, axis=1)
    np.testing.assert_allclose(d["dL"] ** 2 + d["dC"] ** 2 + d["dH"] ** 2, de_ab**2, rtol=1e-9)
    assert np.all(d["dE00"] > 0) and np.all(lab_differences(a, a)["dE00"] == 0)


def test_xyz_channels_use_their_white():
    white = np.array([1.0985, 1.0, 0.3558])  # illuminant A, 2 deg
    s = color_space("xyz", {"white_xyz": white.tolist()})
    np.testing.assert_allclose(s.to_lab([1, 1, 1]), [100, 0, 0], atol=1e-9)
    with pytest.raises(GonioError, match="camera_rgb"):
        color_space("camera_rgb")


def test_flop_index_closed_form():
    assert flop_index(100, 50, 10) == pytest.approx(2.69 * 90**1.11 / 50**0.86)
    assert flop_index(10, 50, 10) == 0.0
    assert flop_index(5, 50, 10) < 0
    assert np.isnan(flop_index(30, 0, 20))  # L*45 = 0: undefined (it was 7.2e11)


def test_flop_index_of_a_black_at_45_is_not_given() -> None:
    from gonio.color.colorimetry import color_space
    from gonio.color.geometry import parse_geometries
    from gonio.color.multiangle import MultiAngleColors

    geos = parse_geometries("45as15,45as45,45as110")
    lab = np.array([[30.0, 0, 0], [0.0, 0, 0], [20.0, 0, 0]])
    c = MultiAngleColors(geos, np.ones((3, 3)), np.ones((3, 3)), lab, color_space("srgb_linear"))
    assert c.flop_index is None


def test_lambertian_material_is_flat_across_angles():
    m = Material(
        get_model("ggx"),
        {"kd": [0.5, 0.5, 0.5], "ks": [0, 0, 0], "alpha": 0.3, "eta": 1.5},
        channels="srgb_linear",
    )
    c = material_colors(m, "astm-e2539")
    np.testing.assert_allclose(c.lab[:, 0], 116 * 0.5 ** (1 / 3) - 16, atol=1e-9)
    np.testing.assert_allclose(c.lab[:, 1:], 0, atol=1e-9)
    assert c.flop_index == pytest.approx(0.0, abs=1e-12)
