"""``gonio plan``: the coverage of the paper's rig, the lamp angles it proposes (checked
against the far-field closed form), and a render of the proposed captures that measure the
geometries the planner promised."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from gonio.cli.main import app
from gonio.color.geometry import GEOMETRY_SETS
from gonio.measure.extract import measure_rig
from gonio.measure.plan import plan_rig, with_proposals
from gonio.measure.rig import Capture, Rig, load_rig
from gonio.measure.simulate import SimulateOptions, simulate

E2194 = GEOMETRY_SETS["astm-e2194"]
PLASTIC = {
    "type": "roughplastic",
    "alpha": 0.2,
    "diffuse_reflectance": {"type": "rgb", "value": [0.2, 0.4, 0.6]},
}


def paper_rig() -> Rig:
    caps = tuple(
        Capture(i, t, 4.6 if t == 0 else 0.0, 1000.0, Path("x"), Path("x"))
        for i, t in enumerate((0.0, -20.0, -30.0, -40.0))
    )
    return Rig.paper(caps)


def test_paper_rig_measures_only_45as110_of_e2194() -> None:
    plan = plan_rig(paper_rig(), E2194, 600, 400)
    assert plan.missed == ["45as-15", "45as15", "45as25", "45as45", "45as75"]
    assert plan.captures[1].geometries.keys() == {"45as110"}
    # one theta_d per capture: half the lamp-camera angle (+- the near-field spread)
    for c, cap in zip(plan.captures, paper_rig().captures, strict=True):
        t, p = np.radians(cap.theta_l_deg), np.radians(cap.phi_l_deg)
        half = np.degrees(np.arccos(np.cos(t) * np.cos(p))) / 2
        assert abs(float(np.median(c.theta_d)) - half) < 1.5  # lamp, camera 1 m away
        assert np.ptp(c.theta_d) < 1.0
    # 45as-15 needs the lamp 105 deg from the camera, behind the axis plane
    assert -110.0 < plan.proposals["45as-15"] < -95.0


def test_proposals_match_the_far_field_closed_form() -> None:
    """Camera and lamp 10 km away: the lamp-camera angle is |2 I - A| exactly."""
    far = paper_rig().with_changes(distance_mm=1e7, fov_deg=8.5e-4)
    caps = tuple(c.__class__(**{**c.__dict__, "light_distance_mm": 1e7}) for c in far.captures)
    plan = plan_rig(far.with_changes(captures=caps), E2194, 600, 400, tol_deg=0.2)
    for g in E2194:
        t = plan.proposals.get(g.name)
        if g.name == "45as110":
            continue
        assert t == pytest.approx(-abs(2 * g.illumination_deg - g.aspecular_deg), abs=0.05)


def test_rig_with_the_proposed_lamps_measures_all_six(tmp_path: Path) -> None:
    rig = paper_rig()
    plan = plan_rig(rig, E2194, 400, 300)
    full = with_proposals(rig, plan)
    assert plan_rig(full, E2194, 400, 300).missed == []
    new = full.with_changes(captures=full.captures[len(rig.captures) :])
    opts = SimulateOptions(width=400, height=300, spp=8, seed=4)
    table = measure_rig(load_rig(simulate(new, PLASTIC, tmp_path, opts))).table.valid_only()
    for g in E2194:
        if g.name == "45as110":  # the paper's theta_L = -20 capture, not re-rendered
            continue
        miss = np.maximum(np.abs(table.theta_i - g.theta_i), np.abs(table.theta_r - g.theta_r))
        assert float(np.min(miss)) <= 1.0, g.name


def test_plan_cli_json_plot_and_bad_input(tmp_path: Path) -> None:
    from gonio.measure.rig import rig_to_toml

    rig_path = tmp_path / "rig.toml"
    caps = tuple(
        c.__class__(**{**c.__dict__, "sample_rows": (90, 180), "white_rows": (220, 310)})
        for c in paper_rig().captures
    )
    rig_path.write_text(rig_to_toml(paper_rig().with_changes(captures=caps), tmp_path))
    png, out = tmp_path / "cov.png", tmp_path / "more.toml"
    runner = CliRunner()
    res = runner.invoke(app, ["plan", str(rig_path), "--json", "--plot", str(png), "-o", str(out)])
    assert res.exit_code == 0, res.output
    data = json.loads(res.output)
    assert data["measured"] == ["45as110"] and png.stat().st_size > 1000
    assert len(load_rig(out, check_files=False).captures) == 9
    for args in (["--size", "600by400"], ["--plot", str(tmp_path / "c.jpg")], ["--tol", "0"]):
        res = runner.invoke(app, ["plan", str(rig_path), *args])
        assert res.exit_code == 2 and "gonio: error:" in res.output, res.output
        assert not (tmp_path / "c.jpg").exists()


def _named_rig(tmp_path: Path, names: list[str | list[str]], **extra: object) -> Rig:
    caps = tuple(
        Capture(
            i,
            t,
            4.6 if t == 0 else 0.0,
            1000.0,
            tmp_path / (n[0] if isinstance(n, list) else n),
            tmp_path / (n[0] if isinstance(n, list) else n),
            sample_frames=tuple(tmp_path / f for f in n) if isinstance(n, list) else (),
            **extra,  # type: ignore[arg-type]
        )
        for i, (t, n) in enumerate(zip((0.0, -20.0, -30.0, -40.0), names, strict=False))
    )
    return Rig.paper(caps)


def test_proposed_captures_get_photographs_of_their_own(tmp_path: Path) -> None:
    """They pointed at capture 1's photographs (capture_0.tiff), which then failed to measure
    as 'cylinder not found' blaming capture_0.tiff."""
    rig = _named_rig(tmp_path, [f"capture_{i}.tiff" for i in range(4)])
    plan = plan_rig(rig, E2194, 600, 400)
    new = with_proposals(rig, plan).captures[4:]
    assert [c.sample.name for c in new] == [f"capture_{i}.tiff" for i in range(4, 9)]
    assert all(c.same_photo and c.sample_rows == rig.captures[0].sample_rows for c in new)
    (tmp_path / "IMG_0110.tif").write_bytes(b"")  # on disk already: skipped
    rig = _named_rig(tmp_path, ["IMG_0107.tif", "IMG_0108.tif", "IMG_0109.tif"])
    names = [c.sample.name for c in with_proposals(rig, plan).captures[3:]]
    assert names[:2] == ["IMG_0111.tif", "IMG_0112.tif"]
    rig = _named_rig(tmp_path, [["gold_a.tiff", "gold_b.tiff"]], sample_exposures=(1.0, 16.0))
    first = with_proposals(rig, plan).captures[1]
    assert [f.name for f in first.sample_frames] == ["gold_a_capture2.tiff", "gold_b_capture2.tiff"]
    assert first.sample_exposures == (1.0, 16.0)


def test_plan_output_says_what_to_photograph_and_measure_names_the_capture(
    tmp_path: Path,
) -> None:
    from gonio.measure.rig import rig_to_toml

    strips = {"sample_rows": (90, 180), "white_rows": (220, 310)}
    rig = _named_rig(tmp_path, [f"capture_{i}.tiff" for i in range(4)], **strips)
    for c in rig.captures:
        c.sample.write_bytes(b"II*\x00")  # present (plan does not read them with --size)
    (tmp_path / "rig.toml").write_text(rig_to_toml(rig, tmp_path))
    out = tmp_path / "more.toml"
    runner = CliRunner()
    res = runner.invoke(
        app, ["plan", str(tmp_path / "rig.toml"), "--size", "600x400", "-o", str(out)]
    )
    assert res.exit_code == 0, res.output
    text = out.read_text()
    assert (
        "# proposed by gonio plan for 45as-15: to be photographed at theta_l_deg = -99.96 into "
        "capture_4.tiff (not taken yet)\n# its rows, exposures and dark frames are capture "
        "1's: check them at this lamp angle (a brighter highlight may need shorter exposures)"
        "\n[[capture]]\ntheta_l_deg = -99.96\n"
    ) in text  # what it copied is said, not left for the user to find
    assert text.count("# proposed by gonio plan") == 5
    more = load_rig(out, check_files=False)
    assert [c.sample.name for c in more.captures] == [f"capture_{i}.tiff" for i in range(9)]
    res = runner.invoke(app, ["measure", str(out), "-o", str(tmp_path / "m.csv")])
    assert res.exit_code == 2
    assert "[[capture]] #5 sample: image file" in res.stderr and "capture_4.tiff" in res.stderr
