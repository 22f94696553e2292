"""ΔE00 per ASTM E2194 geometry in the study (gonio.study.colors), checked independently."""

from __future__ import annotations

import numpy as np
import pytest

from gonio.material import Material, load_material
from gonio.models import get_model
from gonio.samples import PAPER_THETA_L, SampleTable, capture_geometry, in_plane_sweeps
from gonio.study.colors import ANGLE_COLUMNS, GEOMETRY_NAMES, angle_scores, coverage
from gonio.study.demo import BUILTIN_DIR
from study.study_helpers import hand_de00

ABC = {"kd": [0.05, 0.04, 0.02], "A": [2.0, 1.5, 0.8], "B": 300.0, "C": 1.0, "eta": 1.5}


def capture_table(theta_l: tuple[float, ...] = PAPER_THETA_L) -> SampleTable:
    wi, wo, tl = capture_geometry(theta_l, points=200)
    return SampleTable.from_vectors(wi, wo, np.full((len(wi), 3), 0.1), theta_l=tl)


def test_the_papers_captures_reach_only_low_theta_d() -> None:
    # theta_d = |theta_L| / 2 <= 20 deg; 45asA has theta_d = |90 - A| / 2:
    # -15: 52.5, 15: 37.5, 25: 32.5, 45: 22.5 (2.5 past the -40 capture), 75: 7.5, 110: 10
    assert GEOMETRY_NAMES == ["45as-15", "45as15", "45as25", "45as45", "45as75", "45as110"]
    got = coverage(capture_table())
    assert got == ["extrapolated"] * 4 + ["interpolated", "measured"]
    # the retro-reflective capture alone: a line at theta_d = 2.3 deg, no area -> all outside
    assert coverage(capture_table((0.0,))) == ["extrapolated"] * 6
    # a capture at theta_L = -45 (lamp-camera 45 deg) reaches 45as45 exactly
    assert coverage(capture_table((0.0, -20.0, -45.0)))[3] == "measured"
    # theta_L = -43 (theta_d 21.5): a sample within the 2 deg of table_colors, yet beyond the
    # data -> extrapolated, not measured
    assert coverage(capture_table((0.0, -20.0, -43.0)))[3] == "extrapolated"


def test_in_plane_sweeps_cover_more_than_the_captures() -> None:
    wi, wo, tl, _ = in_plane_sweeps(step=1.0)
    table = SampleTable.from_vectors(wi, wo, np.full((len(wi), 3), 0.1), theta_l=tl)
    got = coverage(table)
    assert got.count("extrapolated") < 4  # goniometer sweeps reach larger theta_d
    assert "extrapolated" in got  # but not 45 deg incidence everywhere


def test_angle_scores_are_ciede2000_against_the_truth_by_hand() -> None:
    truth = load_material(BUILTIN_DIR / "blue-green.json")  # cc-ibiza-sunset, neural BRDF
    fit = Material(get_model("abc"), ABC, channels="srgb_linear")
    s = angle_scores(fit, truth, capture_table())
    assert s is not None and s["geometries"] == GEOMETRY_NAMES
    for name, got in zip(GEOMETRY_NAMES, s["dE00"], strict=True):
        aspecular = float(name.split("as")[1])
        assert got == pytest.approx(hand_de00(fit, truth, aspecular), rel=1e-4, abs=1e-3), name
    assert max(s["dE00"]) > 5  # an ABC material is not the paint: the check can fail
    # the truth against itself: zero everywhere
    assert np.allclose(angle_scores(truth, truth, capture_table())["dE00"], 0.0, atol=1e-9)


def test_no_colour_no_angle_scores() -> None:
    fit = Material(get_model("abc"), ABC, channels="camera_rgb")  # uncharacterised: no colour
    assert angle_scores(fit, fit, capture_table()) is None
    assert ANGLE_COLUMNS[-1] == "extrapolated"
