"""OpenPBR's thin film in gonio (`gonio.export.openpbr_film`): fast path, file round trip and
the export of a thin-film material (MaterialX's own shader: `test_openpbr_materialx.py`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from gonio.backend import NUMPY, has_llvm
from gonio.export.openpbr import read_inputs, read_openpbr, write_openpbr
from gonio.export.openpbr_film import OpenPBRFilm, airy_fresnel
from gonio.material import Material
from gonio_testing import drjit_relative_errors

BASE = {"base_color": [0.2, 0.1, 0.05], "base_metalness": 0.0, "specular_weight": 1.0}
BASE |= {"specular_color": [1.0, 1.0, 1.0], "specular_roughness": 0.3, "specular_ior": 1.5}
FILM = {"thin_film_weight": 1.0, "thin_film_thickness": 0.38, "thin_film_ior": 1.6}


@pytest.mark.skipif(not has_llvm(), reason="needs Dr.Jit LLVM")
@pytest.mark.parametrize("metalness", [0.0, 1.0])
def test_drjit_path_equals_the_numpy_reference(metalness: float) -> None:
    params = {**BASE, **FILM, "base_metalness": metalness}
    rel = drjit_relative_errors(OpenPBRFilm(), params, seed=3)
    assert np.quantile(rel, 0.999) < 1e-4 and rel.max() < 2e-2, rel.max()


def test_film_of_no_contrast_is_the_bare_interface() -> None:
    """A film of the base's own index on a dielectric is no film: the Airy sum is the exact
    Fresnel of the base (both polarisations averaged), to the sensitivity fit's accuracy."""
    from gonio.models.terms import fresnel_dielectric

    c = np.linspace(0.2, 1.0, 9)
    got = np.array(airy_fresnel(NUMPY, c, 1.5, 300.0, {"ior": 1.5}))
    np.testing.assert_allclose(got, np.broadcast_to(fresnel_dielectric(NUMPY, c, 1.5), got.shape),
                               atol=2e-3)  # fmt: skip


def test_mtlx_round_trips_the_film(tmp_path: Path) -> None:
    params = {**BASE, **FILM}
    path = write_openpbr(Material(OpenPBRFilm(), params, name="film"), tmp_path / "f.mtlx")
    inputs, _ = read_inputs(path)
    assert inputs["thin_film_thickness"] == pytest.approx(0.38)
    assert inputs["thin_film_ior"] == pytest.approx(1.6) and inputs["thin_film_weight"] == 1.0
    back = read_openpbr(path)
    assert back.model.name == "openpbr_surface_film"
    for k, v in params.items():
        assert back.params[k] == pytest.approx(v), k
