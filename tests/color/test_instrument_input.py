"""Hostile spectral instrument exports: the error names the fault and where, exit 2, no output."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from gonio.cli.main import app
from gonio.color.cxf import read_cxf
from gonio.color.instrument import read_instrument_csv
from gonio.errors import GonioError

runner = CliRunner()
GEOS = ("45as15", "45as45", "45as110")
WL = np.arange(400, 701, 10)


def _spectral_csv(path: Path, scale: float = 1.0, drop: str = "", header: str = "") -> Path:
    """One sample, three geometries, 400-700 nm at 10 nm; ``drop``: a column left out."""
    cols, vals = [], []
    for k, g in enumerate(GEOS):
        for w in WL:
            if f"{g}_{w}" != drop:
                cols.append(f"{g}_{w}")
                vals.append(scale * (0.3 + 0.2 * np.sin(w / 40.0 + k)))
    path.write_text(
        header + "sample," + ",".join(cols) + "\ns1," + ",".join(f"{v:.5f}" for v in vals) + "\n"
    )
    return path


def _fails(tmp_path: Path, src: Path, message: str) -> None:
    out = tmp_path / "out.csv"
    res = runner.invoke(app, ["color", str(src), "--geometry", ",".join(GEOS), "-o", str(out)])
    assert res.exit_code == 2, res.output
    assert message in res.stderr and len(res.stderr.strip().splitlines()) == 1, res.stderr
    assert not out.exists()


def test_missing_wavelength_column_names_the_geometry_that_lacks_it(tmp_path: Path) -> None:
    # the first geometry is complete: the message used to blame it ("geometry 45as15 and others")
    src = _spectral_csv(tmp_path / "m.csv", drop="45as45_550")
    _fails(tmp_path, src, "geometry 45as45 lacks the wavelength column(s) 45as45_550")


def test_percent_reflectance_without_units_header_is_refused(tmp_path: Path) -> None:
    # used to print L* ~ 380 and exit 0
    src = _spectral_csv(tmp_path / "p.csv", scale=100.0)
    _fails(tmp_path, src, "is a percentage, not a 0-1 fraction (CSV: add a '# units: percent'")


def test_percent_with_units_header_equals_fraction(tmp_path: Path) -> None:
    frac = read_instrument_csv(_spectral_csv(tmp_path / "f.csv"))
    pct = read_instrument_csv(
        _spectral_csv(tmp_path / "p.csv", scale=100.0, header="# units: percent\n")
    )
    np.testing.assert_allclose(pct.colors().lab, frac.colors().lab, atol=2e-3)  # 5 decimals


def test_bright_metallic_near_specular_is_not_mistaken_for_percent(tmp_path: Path) -> None:
    # a metallic's 15 deg aspecular reaches reflectance factors of a few (L* ~ 140)
    f = read_instrument_csv(_spectral_csv(tmp_path / "b.csv", scale=6.0))
    assert f.colors().lab[:, 0].max() > 130


def test_percent_cxf_spectrum_is_refused(tmp_path: Path) -> None:
    import re

    shipped = Path(__file__).resolve().parents[2] / "examples" / "instrument" / "byk.cxf"
    assert read_cxf(shipped).spectral

    def percent(m: re.Match[str]) -> str:
        return m.group(1) + " ".join(f"{100 * float(v):g}" for v in m.group(2).split()) + "<"

    text = re.sub(r"(<cc:ReflectanceSpectrum[^>]*>)([^<]*)<", percent, shipped.read_text())
    src = tmp_path / "pct.cxf"
    src.write_text(text)
    with pytest.raises(
        GonioError, match=r"pct.cxf: sample 'batch-1', geometry 45as-15, 540 nm: .* is a percentage"
    ):
        read_cxf(src)


def test_cxf_wavelength_mismatch_names_the_odd_geometry(tmp_path: Path) -> None:
    """The first ColorSpecification on another grid blamed the next geometry read ("45as15:
    wavelengths differ from the others"); the odd one is the one off the common grid."""
    shipped = Path(__file__).resolve().parents[2] / "examples" / "instrument" / "byk.cxf"
    text = shipped.read_text().replace('Increment="10"', 'Increment="5"', 1)  # 45as-15's
    src = tmp_path / "odd.cxf"
    src.write_text(text)
    with pytest.raises(GonioError) as exc:
        read_cxf(src)
    msg = str(exc.value)
    assert "odd.cxf: standard 45as-15: wavelengths 400-" in msg and "in 5 nm steps" in msg
    assert "differ from the 20 other spectra's 400-700 nm in 10 nm steps" in msg


def _wide_csv(path: Path, wl: np.ndarray) -> Path:
    cols = [f"{g}_{w}" for g in GEOS for w in wl]
    vals = [0.3 + 0.2 * np.sin(w / 40.0 + k) for k, _ in enumerate(GEOS) for w in wl]
    path.write_text("sample," + ",".join(cols) + "\ns1," + ",".join(f"{v:.6f}" for v in vals))
    return path


@pytest.mark.parametrize(("illuminant", "observer"), [("D65", "10"), ("D50", "2")])
def test_360_830_nm_export_is_integrated_like_colour_science(
    tmp_path: Path, illuminant: str, observer: str
) -> None:
    # colour's D65/D50 tables stop at 780 nm: a 360-830 nm export used to be refused
    # ("the spectrum covers 300-780 nm but the data span 360-830 nm"); E308's tables and
    # colour's sd_to_XYZ give the wavelengths past 780 nm no weight
    import colour

    wl = np.arange(360, 831, 10)
    f = read_instrument_csv(_wide_csv(tmp_path / "w.csv", wl))
    lab = f.colors(illuminant=illuminant, observer=observer).lab
    cmfs = colour.MSDS_CMFS[
        {"2": "CIE 1931 2 Degree Standard Observer", "10": "CIE 1964 10 Degree Standard Observer"}[
            observer
        ]
    ]
    light = colour.SDS_ILLUMINANTS[illuminant]
    white = colour.sd_to_XYZ(
        colour.SpectralDistribution(np.ones(wl.size), wl), cmfs, light, method="ASTM E308"
    )
    for g in range(len(GEOS)):
        sd = colour.SpectralDistribution(np.asarray(f.spectra)[0, g], wl)
        xyz = colour.sd_to_XYZ(sd, cmfs, light, method="ASTM E308") / white[1]
        ref = colour.XYZ_to_Lab(xyz, colour.XYZ_to_xy(white))
        assert float(colour.delta_E(lab[g], ref, method="CIE 2000")) < 1e-3


def test_weights_past_the_illuminant_end_are_zero() -> None:
    from gonio.sources.spectral_rgb import channel_weights

    wl = np.arange(360.0, 831.0, 10.0)
    w, info = channel_weights(wl, illuminant="D65", space="xyz", observer="10")
    assert np.all(w[wl > 780] == 0) and "no weight beyond 780 nm" in info["integration"]
    inside, _ = channel_weights(wl[wl <= 780], illuminant="D65", space="xyz", observer="10")
    np.testing.assert_allclose(w[wl <= 780], inside, rtol=1e-12)
