"""Camera RAW end to end: a simulated capture written as Bayer DNGs (dark offset in the
BlackLevel tag, no dark frames) goes through rawpy and measures like the TIFFs of the same
render, and both agree with the BSDF's own ``eval``."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from gonio.measure.extract import measure_rig
from gonio.measure.images import read_image
from gonio.measure.rig import Capture, Rig, load_rig
from gonio.measure.simulate import (
    SimulateOptions,
    bsdf_fr,
    make_bands,
    render_capture_set,
    write_capture_set,
)

pytest.importorskip("rawpy")

PLASTIC = {
    "type": "roughplastic",
    "alpha": 0.15,
    "diffuse_reflectance": {"type": "rgb", "value": [0.15, 0.35, 0.6]},
}
OPTS = SimulateOptions(width=400, height=300, spp=16, seed=2, dark_offset=600.0)


@pytest.fixture(scope="module")
def sets(tmp_path_factory) -> tuple[Path, Path]:
    rig = Rig.paper((Capture(0, -30.0, 0.0, 1000.0, Path("x"), Path("x")),))
    bands = make_bands(rig, PLASTIC, OPTS, "plastic")
    rad = render_capture_set(rig, bands, OPTS)
    base = tmp_path_factory.mktemp("raw")
    tiff = write_capture_set(rig, bands, rad, base / "tiff", OPTS)
    dng = write_capture_set(rig, bands, rad, base / "dng", replace(OPTS, file_format="dng"))
    return tiff, dng


def test_dng_black_and_white_level_come_from_the_file(sets) -> None:
    _, dng = sets
    rig = load_rig(dng)
    cap = rig.captures[0]
    assert cap.sample.suffix == ".dng" and cap.dark is None
    img = read_image(cap.sample)
    assert img.meta["black_level"] == [600.0] * 4 and img.meta["white_level"] == 65535.0
    corner = img.data[:5, :5].astype(float)  # off the cylinder: only the pedestal was there
    assert float(corner.max()) <= 1.0


def test_dng_measures_like_tiff_and_like_eval(sets) -> None:
    tiff, dng = sets
    a = measure_rig(load_rig(tiff)).table.valid_only()
    b = measure_rig(load_rig(dng)).table.valid_only()
    common, ia, ib = np.intersect1d(a.theta_r, b.theta_r, return_indices=True)
    assert common.size > 0.8 * len(a.theta_r)
    # LibRaw rescales (c - black) by 65535 / (white - black) in sample and white alike
    diff = np.abs(b.rgb[ib] / a.rgb[ia] - 1.0)
    ref = bsdf_fr(PLASTIC, b.wi, b.wo)
    rel = np.abs(b.rgb / ref - 1.0)
    print(f"\nDNG against TIFF: median {100 * np.median(diff):.3f} %; against eval: median"
          f" {100 * np.median(rel):.3f} %, p90 {100 * np.percentile(rel, 90):.3f} %")  # fmt: skip
    # measured 0.013 %, 0.023 % and 0.14 %: limits of about 3x the median, 2x the p90
    assert float(np.median(diff)) < 5e-4, np.median(diff, axis=0)
    assert float(np.median(rel)) < 1e-3 and float(np.percentile(rel, 90)) < 3e-3
