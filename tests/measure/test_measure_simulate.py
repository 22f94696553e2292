"""End-to-end validation: Mitsuba renders of the paper's rig, measured by gonio, compared with
the BSDF's own ``eval`` at the directions gonio reports (an independent check of geometry,
radiometry and Eq. 7). One render per capture for the whole module: the cylinder carries four
bands (gold, plastic, grey, white), each rig file points ``sample_rows`` at one of them.

Criteria: per capture and channel, the median and the 90th percentile of the relative error
stay below what is achieved with a margin for Monte-Carlo noise (measured, in %: clean renders
gold median <= 0.028 / p90 <= 0.25, plastic 0.011 / 0.075; with sensor noise and a dark offset
0.27 / 6.1; separate photographs at 8 spp 0.013 / 0.68; the gonio ABC plugin 0.015 / 0.14), so
a sub-percent regression fails (issue 4 asked only for 3 % / 10 %). Incidence coverage to >= 60
deg. Rows where the BSDF is below 1e-4 of its peak are left out of the relative error
(Mitsuba's gold lobe underflows to exactly 0 far from the highlight, where a relative error
means nothing).
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
import warnings
from pathlib import Path

import numpy as np
import pytest

from gonio.errors import GonioError
from gonio.measure.extract import measure_rig
from gonio.measure.images import exif_exposure, read_image
from gonio.measure.rig import Capture, Rig, load_rig
from gonio.measure.simulate import (
    Band,
    SimulateOptions,
    band_rows,
    bsdf_fr,
    make_bands,
    render_capture_set,
    simulate,
    write_capture_set,
)
from gonio.samples import SampleTable

GOLD = {"type": "roughconductor", "material": "Au", "alpha": 0.3}
PLASTIC = {
    "type": "roughplastic",
    "alpha": 0.15,
    "diffuse_reflectance": {"type": "rgb", "value": [0.15, 0.35, 0.6]},
}
GREY = {"type": "diffuse", "reflectance": {"type": "rgb", "value": 0.3}}
WHITE = {"type": "diffuse", "reflectance": {"type": "rgb", "value": 0.7866}}
BANDS = [
    Band("gold", GOLD, 26.0, 42.0),
    Band("plastic", PLASTIC, 6.0, 22.0),
    Band("grey", GREY, -22.0, -6.0),
    Band("white", WHITE, -42.0, -26.0),
]
OPTS = SimulateOptions(width=600, height=400, spp=16, seed=3)


def paper_rig() -> Rig:
    caps = tuple(
        Capture(i, t, 4.6 if t == 0 else 0.0, 1000.0, Path("x"), Path("x"))
        for i, t in enumerate((0.0, -20.0, -30.0, -40.0))
    )
    return Rig.paper(caps)


@pytest.fixture(scope="module")
def radiance() -> list[list[np.ndarray]]:
    return render_capture_set(paper_rig(), BANDS, OPTS)


def _rig_for(rig_path: Path, band: str) -> Rig:
    """The written rig with sample_rows pointed at another band."""
    rig = load_rig(rig_path)
    b = next(x for x in BANDS if x.name == band)
    caps = tuple(
        dataclasses.replace(c, sample_rows=band_rows(rig, c, b, OPTS.width, OPTS.height))
        for c in rig.captures
    )
    return rig.with_changes(captures=caps)


@pytest.fixture(scope="module")
def clean_set(radiance, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("clean")
    return write_capture_set(paper_rig(), BANDS, radiance, out, OPTS)


def relative_errors(table: SampleTable, bsdf: dict) -> dict[float, tuple[np.ndarray, ...]]:
    """Per capture: (median, p90) per channel and the largest compared theta_i."""
    t = table.valid_only()
    ref = bsdf_fr(bsdf, t.wi, t.wo)
    out = {}
    for tl in t.theta_l_values():
        m = t.theta_l == tl
        r, f = ref[m], t.rgb[m]
        ok = r > 1e-4 * r.max(axis=0)
        rel = np.where(ok, np.abs(f / np.where(ok, r, 1.0) - 1.0), np.nan)
        cover = float(t.theta_i[m][ok.all(axis=1)].max())
        out[tl] = (np.nanmedian(rel, axis=0), np.nanpercentile(rel, 90, axis=0), cover)
    return out


#: (median, p90) relative-error limits: about 3x the achieved median, 2x the achieved p90
CLEAN = (1e-3, 5e-3)
NOISY = (6e-3, 0.08)  # read noise and shot noise dominate the dark wide-angle columns
SEPARATE = (1e-3, 0.015)  # 8 spp


def show(label: str, errs: dict) -> None:
    """The worst median and p90 over the captures and channels, in %, and the coverage (the
    figures docs/rig.md quotes; under ``pytest -s``)."""
    med = max(float(m.max()) for m, _, _ in errs.values())
    p90 = max(float(p.max()) for _, p, _ in errs.values())
    cover = max(c for *_, c in errs.values())
    print(f"\n{label}: median {100 * med:.3f} %, p90 {100 * p90:.3f} %, theta_i to {cover:.1f} deg")


def passes(errs: dict, limits: tuple[float, float] = CLEAN) -> bool:
    return all(
        (med <= limits[0]).all() and (p90 <= limits[1]).all() for med, p90, _ in errs.values()
    )


@pytest.mark.parametrize(("band", "bsdf"), [("gold", GOLD), ("plastic", PLASTIC)])
def test_builtin_bsdfs_match_their_own_eval(clean_set: Path, band: str, bsdf: dict) -> None:
    res = measure_rig(_rig_for(clean_set, band))
    errs = relative_errors(res.table, bsdf)
    show(band, errs)
    assert sorted(errs) == [-40.0, -30.0, -20.0, 0.0]
    for tl, (med, p90, _) in errs.items():
        assert (med <= CLEAN[0]).all(), (band, tl, med)
        assert (p90 <= CLEAN[1]).all(), (band, tl, p90)
    assert max(c for *_, c in errs.values()) >= 60.0
    for cap in res.captures:
        assert cap.report["theta_i_max_deg"] >= 60.0
        assert abs(cap.report["cylinder"]["radius_error"]) < 0.005
        assert abs(cap.report["cylinder"]["axis_error_px"]) < 0.5


def test_grey_band_measures_rho_over_pi(clean_set: Path) -> None:
    t = measure_rig(_rig_for(clean_set, "grey")).table
    # every column within its own standard error (4 sigma) plus 0.2 %: the grazing columns
    # carry the render's Monte Carlo noise, which the standard error must account for
    err = np.abs(t.rgb - 0.3 / math.pi)
    se = np.stack([t.extra[f"se_{c}"] for c in "RGB"], axis=1)
    assert (err <= 4 * se + 0.002 * 0.3 / math.pi).all()
    assert np.median(np.abs(t.rgb * math.pi / 0.3 - 1)) < 2e-3


@pytest.mark.parametrize("wrong", ["radius", "theta_l_sign", "fov"])
def test_wrong_rig_fails_the_comparison(clean_set: Path, wrong: str) -> None:
    rig = _rig_for(clean_set, "gold")
    if wrong == "radius":
        bad = rig.with_changes(radius_mm=59.0)
    elif wrong == "fov":
        bad = rig.with_changes(fov_deg=8.8)
    else:
        caps = tuple(dataclasses.replace(c, theta_l_deg=-c.theta_l_deg) for c in rig.captures)
        bad = rig.with_changes(captures=caps)
    assert passes(relative_errors(measure_rig(rig).table, GOLD))
    assert not passes(relative_errors(measure_rig(bad, check=False).table, GOLD))
    with pytest.raises(GonioError, match="cylinder not"):
        measure_rig(bad)


def test_noise_dark_offset_and_clipped_highlights(radiance, tmp_path: Path) -> None:
    rig = paper_rig()
    auto = write_capture_set(rig, BANDS, radiance, tmp_path / "auto", OPTS)
    gain = json.loads(load_info(auto))["gain_counts_per_radiance"][0]
    opts = dataclasses.replace(
        OPTS, exposure=2.5 * gain, noise=True, dark_offset=800.0, read_noise=4.0
    )
    path = write_capture_set(rig, BANDS, radiance, tmp_path / "noisy", opts)
    assert load_rig(path).captures[0].dark is not None
    res = measure_rig(_rig_for(path, "gold"))
    clipped = [c.report["clipped_sample_pixels"] for c in res.captures]
    assert clipped[0] > 500  # the retro highlight of gold is clipped ...
    errs = relative_errors(res.table, GOLD)
    show("gold, noisy", errs)
    assert passes(errs, NOISY), errs  # ... and masked: what is left still matches
    assert max(c for *_, c in errs.values()) >= 60.0
    t = res.table
    assert (t.extra["se_G"] > 0).all() and np.isfinite(t.weight).all()


def load_info(rig_path: Path) -> str:
    import tomllib

    return tomllib.loads(rig_path.read_text())["simulate"]["info"]


def test_separate_photographs_with_exposure_ratio(tmp_path: Path) -> None:
    rig = paper_rig()
    rig = rig.with_changes(captures=rig.captures[3:])
    opts = SimulateOptions(width=240, height=160, spp=8, layout="separate")
    path = simulate(rig, PLASTIC, tmp_path / "sep", opts)
    cap = load_rig(path).captures[0]
    assert cap.white != cap.sample and cap.exposure_ratio != 1.0
    errs = relative_errors(measure_rig(load_rig(path)).table, PLASTIC)
    assert passes(errs, SEPARATE), errs
    # the photographs' EXIF says the same ratio (it said 1: every frame was 1/100 s) ...
    exif = exif_exposure(read_image(cap.sample)) / exif_exposure(read_image(cap.white))
    assert exif == pytest.approx(cap.exposure_ratio, rel=1e-6)
    # ... and a rig that leaves the ratio out is refused (1 was used: fr off by the ratio)
    text = path.read_text()
    path.write_text(re.sub(r"exposure_ratio = .*\n", "", text))
    with pytest.raises(GonioError, match=r"white_3\.tiff: its EXIF exposure differs from"):
        measure_rig(load_rig(path))


def test_gonio_material_through_the_plugin(tmp_path: Path) -> None:
    """A gonio analytic material rendered with its Mitsuba plugin measures as the model."""
    from gonio.material import Material
    from gonio.models import get_model

    model = get_model("abc")
    params = model.default_params()
    mat = Material(model, params, name="test-abc")
    mpath = mat.save(tmp_path / "m.json")
    rig = paper_rig()
    rig = rig.with_changes(captures=rig.captures[2:3])
    path = simulate(
        rig, _spec(mpath), tmp_path / "abc", SimulateOptions(width=240, height=160, spp=8)
    )
    t = measure_rig(load_rig(path)).table.valid_only()
    ref = mat.evaluate(t.wi, t.wo)
    ok = ref > 1e-3 * ref.max(axis=0)
    rel = np.abs(t.rgb[ok] / ref[ok] - 1)
    assert np.median(rel) <= CLEAN[0] and np.percentile(rel, 90) <= CLEAN[1]


def _spec(path: Path) -> dict:
    from gonio.measure.simulate import load_bsdf_spec

    return load_bsdf_spec(path)[0]


def test_seeded_noise_is_bit_identical(radiance, tmp_path: Path) -> None:
    rig = paper_rig()
    opts = dataclasses.replace(OPTS, noise=True, dark_offset=100.0)
    a = write_capture_set(rig, BANDS, radiance, tmp_path / "a", opts)
    b = write_capture_set(rig, BANDS, radiance, tmp_path / "b", opts)
    c = write_capture_set(rig, BANDS, radiance, tmp_path / "c", dataclasses.replace(opts, seed=9))
    names = ["capture_0.tiff", "dark_0.tiff", "capture_3.tiff"]
    for n in names:
        assert (a.parent / n).read_bytes() == (b.parent / n).read_bytes()
    assert (a.parent / names[0]).read_bytes() != (c.parent / names[0]).read_bytes()


def test_simulated_rig_declares_the_rendered_linear_srgb(radiance, tmp_path: Path) -> None:
    """Mitsuba renders linear sRGB. A template for a real camera (camera_rgb, the default,
    characterised as a Nikon D200) must not label those pixels camera RGB: its
    characterisation would turn sRGB numbers into wrong CIELAB. The written rig says
    srgb_linear and keeps the template's camera only as provenance."""
    import tomllib

    rig = paper_rig().with_changes(characterisation="nikon-d200")
    assert rig.channels == "camera_rgb"
    path = write_capture_set(rig, BANDS, radiance, tmp_path / "cam", OPTS)
    written = load_rig(path)
    assert written.channels == "srgb_linear" and written.characterisation is None
    info = json.loads(tomllib.loads(path.read_text())["simulate"]["info"])
    assert info["template_camera"] == {"channels": "camera_rgb", "characterisation": "nikon-d200"}
    table = measure_rig(written).table
    assert table.channels == "srgb_linear" and "characterisation" not in table.meta


def test_principal_point_and_camera_offset(tmp_path: Path) -> None:
    """Render with a shifted principal point and an off-axis pinhole: the rig that says so
    measures correctly and finds the cylinder where it should; the default rig does not."""
    rig = paper_rig()
    rig = rig.with_changes(
        captures=rig.captures[3:], principal_point_px=(100.0, 90.0), camera_offset_mm=(4.0, -3.0)
    )
    opts = SimulateOptions(width=240, height=160, spp=8)
    path = simulate(rig, PLASTIC, tmp_path / "pp", opts)
    measured = load_rig(path)
    assert measured.principal_point_px == (100.0, 90.0)
    res = measure_rig(measured)
    assert abs(res.captures[0].report["cylinder"]["axis_error_px"]) < 0.3
    assert passes(relative_errors(res.table, PLASTIC))
    with pytest.raises(GonioError, match="cylinder not where"):
        measure_rig(measured.with_changes(principal_point_px=None))


def test_noise_without_a_dark_offset_warns_of_the_clipped_read_noise() -> None:
    """Read noise clipped at 0 biases the dark frame's mean by ~0.4 sigma (E[max(0, N)] =
    sigma / sqrt(2 pi)); with an offset of 4 sigma the clipped mass is 3e-5: no warning."""
    rig = Rig.paper()
    bsdf = {"type": "diffuse"}
    with pytest.warns(UserWarning, match="clipped at 0"):
        make_bands(rig, bsdf, dataclasses.replace(OPTS, noise=True), "grey")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        make_bands(rig, bsdf, dataclasses.replace(OPTS, noise=True, dark_offset=64.0), "grey")
        make_bands(rig, bsdf, OPTS, "grey")  # no noise: nothing to clip
    rng = np.random.default_rng(0)
    clipped_mean = np.maximum(rng.normal(0.0, 3.0, 200_000), 0.0).mean()
    assert clipped_mean == pytest.approx(3.0 / math.sqrt(2 * math.pi), rel=0.02)
