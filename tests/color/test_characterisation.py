"""Camera characterisation: synthetic cameras with a known answer, the D200, chart photos."""

import json

import numpy as np
import pytest

from gonio.color.characterisation import (
    Characterisation,
    characterise_chart,
    characterise_sensitivities,
    chart_patch_rgb,
    read_characterisation,
    training_reflectances,
)
from gonio.color.colorimetry import UNCHARACTERISED_NOTE, color_space, color_space_or_fallback
from gonio.errors import GonioError
from gonio.sources.spectral import Sensitivities, channel_weights

MIX = np.array([[0.9, 0.3, 0.0], [0.2, 1.0, 0.1], [0.0, 0.1, 1.2]])


def synthetic_camera(observer: str = "CIE 1964 10 Degree Standard Observer") -> Sensitivities:
    """Sensitivities = a known linear mix of the CIE colour-matching functions, on their own
    1 nm grid (so the mix holds at every nanometre the E308 weights, Eq. SP.2, read)."""
    import colour

    cmfs = colour.MSDS_CMFS[observer]
    return Sensitivities("synthetic", cmfs.wavelengths, np.asarray(cmfs.values) @ MIX.T)


def known_matrix(white: np.ndarray) -> np.ndarray:
    # rgb_c = (MIX xyz)_c / (MIX white)_c  =>  xyz = MIX^-1 diag(MIX white) rgb
    return np.linalg.inv(MIX) @ np.diag(MIX @ white)


@pytest.mark.parametrize("method", ["lstsq", "de00"])
def test_synthetic_camera_known_answer(method):
    c = characterise_sensitivities(synthetic_camera(), rig_illuminant="D65", method=method)
    assert c.training["dE00_max"] < 0.1 and c.training["n"] == 190
    np.testing.assert_allclose(c.matrix, known_matrix(c.white_xyz), atol=1e-6)
    np.testing.assert_allclose(c.matrix @ np.ones(3), c.white_xyz, atol=1e-12)


def test_d200_reports_training_de00_and_root_polynomial_helps():
    lin = characterise_sensitivities("nikon-d200", rig_illuminant="D65")
    assert 0 < lin.training["dE00_mean"] < lin.training["dE00_max"]
    rp = characterise_sensitivities("nikon-d200", rig_illuminant="D65", root_polynomial=True)
    assert rp.training["dE00_mean"] < lin.training["dE00_mean"]
    # the de00 fit may not be worse in mean ΔE00 than its least-squares start
    de = characterise_sensitivities("nikon-d200", rig_illuminant="D65", method="de00")
    assert de.training["dE00_mean"] <= lin.training["dE00_mean"] + 1e-9
    # a colour space built from it maps the perfect diffuser to L* = 100
    np.testing.assert_allclose(
        color_space("camera_rgb", characterisation=rp).to_lab([1, 1, 1]), [100, 0, 0], atol=1e-6
    )


def test_matrix_file_round_trip(tmp_path):
    c = characterise_sensitivities("nikon-d200", root_polynomial=True)
    path = c.save(tmp_path / "m.json")
    back = read_characterisation(path)
    np.testing.assert_array_equal(back.matrix, c.matrix)
    np.testing.assert_array_equal(back.root_polynomial, c.root_polynomial)
    rgb = np.array([[0.2, 0.3, 0.1], [0.9, 0.8, 0.7]])
    np.testing.assert_allclose(back.to_xyz(rgb), c.to_xyz(rgb))
    # a table whose meta stores the characterisation converts with it
    s = color_space("camera_rgb", {"characterisation": c.to_dict()})
    np.testing.assert_allclose(s.to_xyz(rgb), c.to_xyz(rgb))
    (tmp_path / "bad.json").write_text(json.dumps({"gonio_characterisation": 1, "matrix": [1]}))
    with pytest.raises(GonioError, match=r"bad\.json"):
        read_characterisation(tmp_path / "bad.json")


def test_uncharacterised_camera_rgb_falls_back_with_a_note():
    s = color_space_or_fallback("camera_rgb")
    assert s.note == UNCHARACTERISED_NOTE
    np.testing.assert_allclose(s.matrix, color_space("srgb_linear").matrix)


# ---------------------------------------------------------------------- chart photos
CORNERS = np.array([[30.0, 20.0], [410.0, 35.0], [395.0, 290.0], [40.0, 270.0]])


def _homography(src, dst):
    from gonio.color.characterisation import _homography as h

    return h(np.asarray(src, float), np.asarray(dst, float))


def render_chart(patch_rgb, corners=CORNERS, size=(320, 440), surround=0.01):
    """A perspective photo of a 6x4 patch grid (patches 80 % of the pitch, dark surround)."""
    h, w = size
    hinv = _homography(corners, [[0, 0], [6, 0], [6, 4], [0, 4]])
    yy, xx = np.mgrid[0:h, 0:w] + 0.5
    q = hinv @ np.stack([xx.ravel(), yy.ravel(), np.ones(xx.size)])
    u, v = q[0] / q[2], q[1] / q[2]
    img = np.full((h * w, 3), surround)
    inside = (u >= 0) & (u < 6) & (v >= 0) & (v < 4)
    fu, fv = u - np.floor(u), v - np.floor(v)
    patch = inside & (np.abs(fu - 0.5) < 0.4) & (np.abs(fv - 0.5) < 0.4)
    k = (np.floor(v[patch]) * 6 + np.floor(u[patch])).astype(int)
    img[patch] = patch_rgb[k]
    return img.reshape(h, w, 3)


def chart_camera_rgb(camera, illuminant):
    wl, refl, _ = training_reflectances("colorchecker")
    w, _ = channel_weights(wl, camera, illuminant, "camera")
    return refl @ w


def test_chart_sampling_finds_the_patches():
    truth = chart_camera_rgb("nikon-d200", "A") * 0.6
    img = render_chart(truth)
    got = chart_patch_rgb(img, CORNERS)
    np.testing.assert_allclose(got, truth, rtol=1e-12)
    # a wrong corner order samples the surround or other patches: the answer differs
    bad = chart_patch_rgb(img, CORNERS[[1, 0, 3, 2]])
    assert not np.allclose(bad, truth)


def test_chart_characterisation_of_a_synthetic_camera():
    truth = chart_camera_rgb(synthetic_camera(), "D65") * 0.45
    c = characterise_chart(chart_patch_rgb(render_chart(truth), CORNERS), illuminant="D65")
    assert c.training["dE00_max"] < 0.1
    np.testing.assert_allclose(c.matrix, known_matrix(c.white_xyz), rtol=1e-6, atol=1e-8)


def test_chart_clipped_and_out_of_frame_patches():
    truth = chart_camera_rgb("nikon-d200", "A")
    img = render_chart(truth * 1.2)  # the white patch (19) exceeds 1.0
    with pytest.raises(GonioError, match=r"patch 19 \(white 9.5.*clipped"):
        chart_patch_rgb(np.minimum(img, 1.0), CORNERS)
    off = np.add(CORNERS, [[-60, 0], [0, 0], [0, 0], [-60, 0]])
    with pytest.raises(GonioError, match=r"patch 1 \(dark skin\).*outside"):
        chart_patch_rgb(render_chart(truth * 0.5, off), off)
    with pytest.raises(GonioError, match="4 \\(x, y\\)"):
        chart_patch_rgb(render_chart(truth * 0.5), CORNERS[:3])


def test_characterisation_validates():
    with pytest.raises(GonioError):
        Characterisation(np.eye(2), np.ones(3))
    with pytest.raises(GonioError, match="method"):
        characterise_sensitivities("nikon-d200", method="magic")
    with pytest.raises(GonioError, match="illuminant"):
        characterise_sensitivities("nikon-d200", illuminant="D42")


def test_spectral_to_rgb_records_the_characterisation_of_camera_rgb(tmp_path) -> None:
    """The API, `gonio gcms` and a study's GCMS data share one route: camera RGB carries the
    characterisation of its camera under the conversion's own illuminant; other spaces carry
    none, and the numbers are `to_rgb`'s."""
    from pathlib import Path

    from gonio.color.characterisation import characterise_sensitivities, spectral_to_rgb
    from gonio.sources.spectral import read_gcms_csv
    from gonio.study.data import _gcms_table
    from gonio.study.schema import SampleSpec

    src = Path(__file__).parents[2] / "examples" / "gcms_example.csv"
    spectral = read_gcms_csv(src)
    recorded = {}
    for illuminant in ("A", "D65"):
        table = spectral_to_rgb(spectral, camera="nikon-d200", illuminant=illuminant)
        expected = characterise_sensitivities("nikon-d200", rig_illuminant=illuminant)
        assert table.meta["characterisation"] == expected.to_dict()
        np.testing.assert_array_equal(table.rgb, spectral.to_rgb(illuminant=illuminant).rgb)
        recorded[illuminant] = table.meta["characterisation"]["matrix"]
    assert recorded["A"] != recorded["D65"]
    srgb = spectral_to_rgb(spectral, space="srgb")
    assert srgb.channels == "srgb_linear" and "characterisation" not in srgb.meta
    np.testing.assert_array_equal(srgb.rgb, spectral.to_rgb(space="srgb").rgb)
    # a study whose GCMS data are camera RGB (before: no characterisation, colours fell back
    # to "indicative only" linear sRGB in its E2194 table)
    spectral.write(tmp_path / "g.npz")
    spec = SampleSpec("s", "file", str(src), gcms=str(tmp_path / "g.npz"))
    assert _gcms_table(spec).meta["characterisation"] == characterise_sensitivities().to_dict()
