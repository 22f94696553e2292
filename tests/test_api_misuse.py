"""Wrong use of the Python API gives a GonioError that says what is wrong, never a raw numpy /
Python error or silently wrong numbers (the researcher's walk-through of 2026-12-24)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from gonio.data import published_fit
from gonio.errors import GonioError
from gonio.fit import fit
from gonio.material import Material, sample_material
from gonio.metrics import score
from gonio.models import get_model
from gonio.samples import SampleTable

ABC = published_fit("abc", "blue-metallic-paint")
W = np.array([[np.sin(0.5), 0.0, np.cos(0.5)]])
V = np.array([[-np.sin(0.5), 0.0, np.cos(0.5)]])
QUICK = {"population": 8, "max_generations": 2, "stall_generations": 2, "uncertainty": False}


@pytest.fixture(scope="module")
def table() -> SampleTable:
    return sample_material(Material(get_model("abc"), ABC), seed=1)


@pytest.mark.parametrize(
    ("wi", "wo", "message"),
    [
        (2 * W, 2 * V, "has length 2, not 1"),
        ([[np.nan, 0.0, 1.0]], V, "is NaN/inf"),
        (np.zeros((4, 2)), np.zeros((4, 2)), "has shape (4, 2): expected (N, 3)"),
        (np.repeat(W, 4, 0), np.repeat(V, 5, 0), "shapes (4, 3) and (5, 3)"),
    ],
)
def test_evaluate_refuses_bad_directions(wi, wo, message: str) -> None:
    for name in ("abc", "lafortune"):
        model = get_model(name)
        with pytest.raises(GonioError, match=re.escape(message)):
            model.evaluate(wi, wo, model.default_params())
    with pytest.raises(GonioError, match=re.escape(message)):
        Material(get_model("abc"), ABC).evaluate(wi, wo)


def test_evaluate_accepts_unit_float32_and_one_direction_against_many() -> None:
    model = get_model("abc")
    many = np.repeat(V, 5, 0)
    one = model.evaluate(W, V, ABC)
    np.testing.assert_array_equal(model.evaluate(W, many, ABC), np.repeat(one, 5, 0))
    w32, v32 = W.astype(np.float32), V.astype(np.float32)
    np.testing.assert_allclose(model.evaluate(w32, v32, ABC), one, rtol=1e-5)


def test_fit_takes_a_table_or_its_path_and_refuses_anything_else(
    table: SampleTable, tmp_path: Path
) -> None:
    path = table.write(tmp_path / "t.csv")
    by_path = fit(str(path), "abc", seed=3, **QUICK)
    by_table = fit(table, "abc", seed=3, **QUICK)
    np.testing.assert_array_equal(by_path.material.vector, by_table.material.vector)
    with pytest.raises(GonioError, match=r"table must be a SampleTable .* got ndarray"):
        fit(np.zeros((10, 3)), "abc")


@pytest.mark.parametrize(
    ("option", "value"),
    [("seed", "x"), ("seed", 1.5), ("seed", -1), ("population", "12"), ("population", 10.5),
     ("population", 3), ("max_generations", 0), ("restarts", True),
     ("population", float("nan")), ("seed", float("inf"))],
)  # fmt: skip
def test_fit_refuses_non_integer_counts(table: SampleTable, option: str, value) -> None:
    with pytest.raises(GonioError, match=f"{option} must be an integer"):
        fit(table, "abc", **{**QUICK, option: value})


def test_integral_floats_are_counts(table: SampleTable) -> None:
    a = fit(table, "abc", seed=2, **{**QUICK, "population": 8.0})
    b = fit(table, "abc", seed=2, **QUICK)
    np.testing.assert_array_equal(a.material.vector, b.material.vector)


def test_sample_material_refuses_a_string_seed() -> None:
    with pytest.raises(GonioError, match="seed must be an integer"):
        sample_material(Material(get_model("abc"), ABC), seed="a")


def test_score_with_swapped_arguments(table: SampleTable) -> None:
    mat = Material(get_model("abc"), ABC)
    assert score(mat, table)["n_samples"] == len(table)
    with pytest.raises(GonioError, match=r"score\(material, table\): got SampleTable and Material"):
        score(table, mat)


def test_material_takes_a_model_name_and_checks_its_channels() -> None:
    by_name = Material("abc", ABC)
    assert by_name.model is get_model("abc")
    np.testing.assert_array_equal(by_name.evaluate(W, V), get_model("abc").evaluate(W, V, ABC))
    with pytest.raises(GonioError, match="unknown model"):
        Material("abcd", ABC)
    with pytest.raises(GonioError, match="channels 'sRGB' is not one of"):
        Material("abc", ABC, channels="sRGB")
    with pytest.raises(GonioError, match="model must be a model name or a gonio Model"):
        Material(3, ABC)


def test_table_construction_and_selection_refuse_mismatched_shapes(table: SampleTable) -> None:
    wi, wo = np.repeat(W, 4, 0), np.repeat(V, 5, 0)
    with pytest.raises(GonioError, match="same N, got"):
        SampleTable.from_vectors(wi, wo, np.ones((4, 3)))
    with pytest.raises(GonioError, match="2 theta_i but 3 theta_r"):
        SampleTable.from_in_plane([0, 10], [0, 10, 20], np.ones((3, 3)))
    with pytest.raises(GonioError, match="select: a mask of"):
        table.select(np.ones(3, dtype=bool))
    with pytest.raises(GonioError, match="select: row indices outside"):
        table.select(np.array([0, len(table)]))
    assert len(table.select(np.array([0, -1]))) == 2
    with pytest.raises(GonioError, match="with_rgb"):
        table.with_rgb(np.zeros((3, 3)))
    with pytest.raises(GonioError, match="give numbers"):
        table.subset_theta_l("0,-20")


def test_concat_refuses_tables_whose_channels_differ(table: SampleTable) -> None:
    other = table.with_rgb(table.rgb, channels="srgb_linear")
    assert len(SampleTable.concat([table, table])) == 2 * len(table)
    with pytest.raises(GonioError, match=r"table 2.s channels \(srgb_linear"):
        SampleTable.concat([table, other])
    white = table.with_rgb(table.rgb, channels="xyz", white_xyz=[0.95, 1.0, 1.09])
    white2 = table.with_rgb(table.rgb, channels="xyz", white_xyz=[1.0, 1.0, 1.0])
    with pytest.raises(GonioError, match="do not mean table 1's"):
        SampleTable.concat([white, white2])


def test_nfev_is_the_fits_own_count_everywhere(table: SampleTable) -> None:
    """The printed count, the result and the provenance agree, and the uncertainty record's
    Jacobian is not counted as the fit's (184 printed against 32 recorded)."""
    with_unc = fit(table, "abc", seed=4, **{**QUICK, "uncertainty": True})
    without = fit(table, "abc", seed=4, **QUICK)
    assert with_unc.nfev == with_unc.material.provenance["nfev"] == without.nfev
    assert without.nfev >= QUICK["population"] * 2  # the GA's generations are in it
