"""fit -> write -> read back -> score: the fidelity rows, the data source, and the CLI."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from gonio.cli.main import app
from gonio.errors import GonioError
from gonio.export.targets import TARGETS, export_all, export_to, source_table
from gonio.material import Material, load_material, sample_material
from gonio.metrics import score
from gonio.models import get_model

runner = CliRunner()
GGX = {"kd": [0.15, 0.25, 0.4], "ks": [0.9, 0.7, 0.5], "alpha": 0.2, "eta": 1.5}


def _ggx() -> Material:
    return Material(get_model("ggx"), GGX, name="ggx-paint")


@pytest.fixture(scope="module")
def all_results(tmp_path_factory: pytest.TempPathFactory) -> list:
    return export_all(_ggx(), tmp_path_factory.mktemp("all"))


def test_every_target_writes_and_scores_its_read_back_file(all_results: list) -> None:
    assert [r.target.name for r in all_results] == list(TARGETS)
    table = source_table(_ggx())
    for r in all_results:
        assert r.path.is_file() and r.path.stat().st_size > 0
        # the score is the read-back material's, on the same data
        assert r.scores["M2"] == pytest.approx(score(r.material, table)["M2"], rel=1e-12)
        assert set(r.de00) == {
            "45as-15", "45as15", "45as25", "45as45", "45as75", "45as110"
        }  # fmt: skip
        row = r.row()
        assert row["dE00_max"] == max(r.de00.values())
        if r.target.model is not None:
            assert f"ΔE00 at {row['dE00_worst_geometry']}" in r.limitation()


def test_fidelity_ranks_the_targets_by_how_much_of_ggx_they_hold(all_results: list) -> None:
    rows = {r.target.name: r.row() for r in all_results}
    # the gonio plugin scene is the source itself; the native Mitsuba blend differs from GGX
    # only in Smith G; glTF's Schlick Fresnel and diffuse coupling cost more
    assert rows["mitsuba"]["M2"] == 0.0 and rows["mitsuba"]["dE00_max"] == 0.0
    assert rows["mitsuba-native"]["M2"] < 0.01 and rows["mitsuba-native"]["dE00_max"] < 0.5
    assert rows["mitsuba-native"]["M2"] < 0.3 * rows["gltf"]["M2"]
    for name in ("gltf", "openpbr", "usd"):
        assert 0.0 < rows[name]["M2"] < 0.05
    # OpenPBR is fitted as gonio's model of OpenPBR itself (not the glTF proxy)
    assert rows["openpbr"]["model"] == "openpbr_surface"
    assert rows["openpbr"]["M2"] != rows["gltf"]["M2"]


def test_a_colour_shifting_paint_is_reported_as_what_gltf_cannot_hold(tmp_path: Path) -> None:
    # cc-ibiza-sunset is a colour-changing (goniochromatic) MERL-like paint
    paint = load_material("nbrdf:cc-ibiza-sunset")
    r = export_to(paint, "gltf", tmp_path / "p.gltf")
    _, worst = r.worst_geometry
    assert worst > 3.0, r.de00  # measured: the fit cannot follow the hue change
    assert "no colour shift" in r.limitation() and f"{worst:.1f}" in r.limitation()


def test_the_source_table_is_the_materials_data_when_there_is_some(tmp_path: Path) -> None:
    ggx = _ggx()
    data = sample_material(ggx, theta_i=(10.0, 50.0), step=2.0, noise=0.05, seed=3)
    path = tmp_path / "data.csv"
    data.write(path)
    fitted = Material(ggx.model, GGX, name="fit", provenance={"data": str(path)})
    table = source_table(fitted)
    assert len(table) == len(data)
    np.testing.assert_allclose(table.rgb, data.rgb, rtol=1e-6)
    # no data: dense samples of the material itself
    assert len(source_table(ggx)) > 2 * len(data)
    r = export_to(fitted, "mitsuba-native", tmp_path / "n.xml")
    assert r.source_scores["M2"] > 0.0  # the source model's own error on noisy data
    assert r.scores["M2"] < 2.0 * r.source_scores["M2"]


def _small(tmp_path: Path) -> Path:
    """The GGX paint with a small noisy data table attached (fast fits for the CLI tests)."""
    data = sample_material(_ggx(), theta_i=(10.0, 50.0), step=3.0, noise=0.03, seed=5)
    data.write(tmp_path / "small.csv")
    m = Material(
        get_model("ggx"), GGX, name="ggx-paint", provenance={"data": str(tmp_path / "small.csv")}
    )
    return m.save(tmp_path / "ggx.json")


def test_cli_export_to_gltf_prints_the_fidelity(tmp_path: Path) -> None:
    src = _small(tmp_path)
    out = tmp_path / "g.glb"
    res = runner.invoke(app, ["export", str(src), "--to", "gltf", "-o", str(out)])
    assert res.exit_code == 0, res.output
    assert out.is_file()
    for word in ("M1", "M2", "Err", "ΔE00", "45as", "no colour shift"):
        assert word in res.output
    per = res.output.split("ΔE00 per geometry:", 1)[1].splitlines()[0].split()
    assert per[0::2] == ["45as-15", "45as15", "45as25", "45as45", "45as75", "45as110"]
    assert max(float(v) for v in per[1::2]) == pytest.approx(
        float(res.output.split("max ", 1)[1].split()[0]), abs=0.006
    )
    out = tmp_path / "s.xml"
    res = runner.invoke(app, ["export", str(src), "--to", "mitsuba", "-o", str(out), "--json"])
    assert json.loads(res.stdout)["target"] == "mitsuba" and out.is_file()
    assert "and beside it its scene assets gonio-sky-v1.exr" in " ".join(res.stderr.split())


def test_cli_export_all_writes_a_summary(tmp_path: Path) -> None:
    src = _small(tmp_path)
    before = {p.name for p in tmp_path.iterdir()}
    res = runner.invoke(app, ["export", str(src), "--all", "-o", str(tmp_path), "--size", "32"])
    assert res.exit_code == 0, res.output
    rows = json.loads((tmp_path / "export-summary.json").read_text())
    assert [r["target"] for r in rows] == list(TARGETS)
    assert all(Path(r["file"]).is_file() for r in rows)
    # the count is every file written: the exports and the scene asset beside the scenes
    new = {p.name for p in tmp_path.iterdir()} - before - {"export-summary.json", "index.html"}
    assert "gonio-sky-v1.exr" in new
    said = " ".join(res.stderr.split())
    assert f"wrote {len(new)} files ({len(rows)} exports and scene assets gonio-sky-v1.exr)" in said
    assert set(rows[0]["dE00"]) == {"45as-15", "45as15", "45as25", "45as45", "45as75", "45as110"}
    page = (tmp_path / "index.html").read_text()
    assert "Fidelity of each target" in page and "gonio-viewer" in page
    for r in rows:  # every target's ΔE00 at 45as-15 is in the page's table
        assert f"{r['dE00']['45as-15']:.2f}" in page


def test_cli_export_refuses_bad_targets(tmp_path: Path) -> None:
    src = _ggx().save(tmp_path / "ggx.json")
    res = runner.invoke(app, ["export", str(src), "--to", "axf", "-o", str(tmp_path / "a.axf")])
    assert res.exit_code == 2 and "unknown export target 'axf'" in res.output
    res = runner.invoke(app, ["export", str(src), "-o", str(tmp_path / "a.gltf")])
    assert res.exit_code == 2 and "--to" in res.output
    (tmp_path / "afile").write_text("x")
    res = runner.invoke(app, ["export", str(src), "--all", "-o", str(tmp_path / "afile")])
    assert res.exit_code == 2 and "not a folder" in res.output
    res = runner.invoke(app, ["export", str(src), "--all", "-o", str(tmp_path / "no" / "dir")])
    assert res.exit_code == 2 and "does not exist" in res.output
    before = sorted(tmp_path.iterdir())
    res = runner.invoke(app, ["export", str(src), "--to", "gltf", "--all", "-o", str(tmp_path)])
    assert res.exit_code == 2 and "--to gltf and --all conflict" in res.stderr
    res = runner.invoke(app, ["export", str(src), "--to", "gltf", "--scene", "cornell", "-o",
                              str(tmp_path / "s.gltf")])  # fmt: skip
    assert res.exit_code == 2 and "--scene applies to the Mitsuba exports" in res.stderr
    assert sorted(tmp_path.iterdir()) == before


def test_export_all_removes_its_files_when_a_target_fails(tmp_path: Path, monkeypatch) -> None:
    import dataclasses

    from gonio.errors import GonioError
    from gonio.export import targets

    def refuse(*args, **kwargs):
        raise GonioError("usd: refused")

    (tmp_path / "keep.txt").write_text("not ours")
    broken = {**targets.TARGETS, "usd": dataclasses.replace(targets.TARGETS["usd"], write=refuse)}
    monkeypatch.setattr(targets, "TARGETS", broken)
    table = sample_material(_ggx(), theta_i=(10.0, 50.0), step=6.0)
    monkeypatch.setattr(targets, "source_table", lambda m: table)
    with pytest.raises(GonioError, match="refused"):
        export_all(_ggx(), tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep.txt"]


def test_cli_export_all_makes_its_folder_and_removes_it_on_failure(
    tmp_path: Path, monkeypatch
) -> None:
    """`--all -o DIR` (docs/export.md's command) makes DIR; a failed run leaves no folder."""
    import dataclasses

    from gonio.errors import GonioError
    from gonio.export import targets

    src = _small(tmp_path)
    res = runner.invoke(app, ["export", str(src), "--all", "-o", str(tmp_path / "new")])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "new" / "export-summary.json").is_file()
    plain = (tmp_path / "new" / "ggx-paint-mitsuba.xml").read_text()
    res = runner.invoke(app, ["export", str(src), "--all", "--scene", "cornell", "-o",
                              str(tmp_path / "box")])  # fmt: skip
    assert res.exit_code == 0, res.output  # --scene reaches the Mitsuba scenes of --all
    box = (tmp_path / "box" / "ggx-paint-mitsuba.xml").read_text()
    assert box.count("rectangle") > plain.count("rectangle")

    def refuse(*args, **kwargs):
        raise GonioError("usd: refused")

    broken = {**targets.TARGETS, "usd": dataclasses.replace(targets.TARGETS["usd"], write=refuse)}
    monkeypatch.setattr(targets, "TARGETS", broken)
    res = runner.invoke(app, ["export", str(src), "--all", "-o", str(tmp_path / "failed")])
    assert res.exit_code == 2 and "refused" in res.output
    assert not (tmp_path / "failed").exists()


@pytest.mark.parametrize(
    ("model", "params", "brdf"),
    [
        ("thin_film", {"kd": [0.05] * 3, "ks": [1.0] * 3, "alpha": 0.2, "d": 380.0,
                       "eta_film": 1.5, "eta": 1.5, "kappa": 0.0}, False),
        ("abc_rgb", {"kd": [0.2, 0.3, 0.4], "A": [3.0, 2.0, 1.0], "B": [300.0, 200.0, 60.0],
                     "C": [0.9, 1.1, 0.6], "eta": [1.4, 1.5, 2.0]}, True),
    ],
)  # fmt: skip
def test_export_all_of_a_goniochromatic_model_says_which_target_cannot_hold_it(
    tmp_path: Path, monkeypatch, model: str, params: dict, brdf: bool
) -> None:
    """`gonio export --all` exported nothing for the new models (the BRDF Explorer target,
    which needs GLSL, failed the whole run). Now a target that cannot hold the model is named
    with why, in the summary, the output and the page, and the others are written; the
    per-channel lobes have GLSL (generated from their base's), so they reach it too. Asking
    for that target alone fails at once, with no file."""
    from gonio.export import targets

    src = Material(get_model(model), params, name=model, channels="srgb_linear")
    small = sample_material(src, theta_i=(10.0, 50.0), step=6.0)
    monkeypatch.setattr(targets, "source_table", lambda m: small)
    path = src.save(tmp_path / "m.json")
    out = tmp_path / "out"
    out.mkdir()
    res = runner.invoke(app, ["export", str(path), "--all", "-o", str(out), "--size", "32"])
    assert res.exit_code == 0, res.output
    rows = json.loads((out / "export-summary.json").read_text())
    written = [r["target"] for r in rows if r["file"]]
    assert written == [t for t in TARGETS if brdf or t != "brdf"]
    skipped = [r for r in rows if r.get("skipped")]
    page = (out / "index.html").read_text()
    if brdf:
        assert not skipped and (out / f"{model}-brdf.brdf").is_file()
    else:
        assert [r["target"] for r in skipped] == ["brdf"]
        assert "no GLSL for model 'thin_film'" in skipped[0]["skipped"]
        assert "BRDF Explorer .brdf: not exported: no GLSL" in " ".join(res.output.split())
        assert "Not exported" in page
        one = runner.invoke(
            app, ["export", str(path), "--to", "brdf", "-o", str(tmp_path / "x.brdf")]
        )
        assert one.exit_code == 2 and "cannot hold thin_film" in one.output
        assert not (tmp_path / "x.brdf").exists()


def test_usd_materialx_network_is_the_openpbr_fit_with_its_film(
    tmp_path: Path, monkeypatch
) -> None:
    """USD's OpenPBR MaterialX network was the UsdPreviewSurface fit mapped (clearcoat to coat),
    so a thin film never reached it, though `thin_film_*` can hold one. It is now the OpenPBR
    target's own fit, film included when that fit keeps it: the same inputs as the `.mtlx`
    export (float32), and the note gives its ΔE00 beside the preview's."""
    from gonio.export import targets
    from gonio.export.openpbr import read_inputs
    from gonio.export.usd import read_usd

    film = {"kd": [0.05] * 3, "ks": [1.0] * 3, "alpha": 0.2, "d": 380.0, "eta_film": 1.5,
            "eta": 1.5, "kappa": 0.0}  # fmt: skip
    for src in (
        Material(get_model("thin_film"), film, name="film", channels="srgb_linear"),
        _ggx(),
    ):
        small = sample_material(src, theta_i=(10.0, 50.0), step=6.0)
        monkeypatch.setattr(targets, "source_table", lambda m, t=small: t)
        fits: dict = {}
        usd = export_to(src, "usd", tmp_path / f"{src.name}.usda", fits=fits)
        mtlx = export_to(src, "openpbr", tmp_path / f"{src.name}.mtlx", fits=fits)
        network = read_usd(usd.path)[1]
        inputs = read_inputs(mtlx.path)[0]
        assert set(network) == set(inputs)
        for k, v in inputs.items():
            np.testing.assert_allclose(network[k], v, rtol=1e-6, err_msg=k)
        has_film = "thin_film_thickness" in inputs
        assert has_film == (src.name == "film")  # the film is closer than none here
        if has_film:
            assert network["thin_film_thickness"] == pytest.approx(0.38, rel=1e-6)
        note = usd.limitation()
        g, v = mtlx.worst_geometry
        assert "MaterialX network: the OpenPBR target's own fit" in note
        workflow = usd.row()["variant"]  # the preview's own figure, named with its workflow
        assert f"ΔE00 at {g} = {v:.1f}; UsdPreviewSurface ({workflow}): ΔE00 at" in note


@pytest.mark.parametrize(
    ("params", "workflow"),
    [  # a dielectric with a coloured specular (pearl-like) and a coloured metal (no diffuse)
        ({"kd": [0.1, 0.3, 0.5], "ks": [1.0, 0.6, 0.2], "alpha": 0.2, "eta": 1.5}, "specular"),
        ({"kd": [0.0, 0.0, 0.0], "ks": [1.0, 0.75, 0.35], "alpha": 0.2, "eta": 20.0}, "metallic"),
    ],
)
def test_usd_writes_the_closer_workflow(tmp_path: Path, params: dict, workflow: str) -> None:
    """USD fits UsdPreviewSurface in both workflows and writes the one closer to the source in
    ΔE00 (worst E2194 geometry). Before, only the metallic workflow was written, where a
    dielectric's coloured specular can only be a metal's, with a metal's dark diffuse."""
    from pxr import Usd, UsdShade

    src = Material(get_model("ggx"), params, name=f"{workflow}-case", channels="srgb_linear")
    small = sample_material(src, theta_i=(10.0, 50.0), step=6.0)
    r = export_to(src, "usd", tmp_path / "x.usda", table=small)
    row = r.row()
    other = "metallic" if workflow == "specular" else "specular"
    assert row["variant"] == f"{workflow} workflow"
    figures = row["variant_dE00_max"]
    assert figures[f"{workflow} workflow"] == pytest.approx(row["dE00_max"], abs=0.05)
    assert row["dE00_max"] < figures[f"{other} workflow"] - 0.5  # clearly closer
    assert f"written in the {workflow} workflow" in r.limitation()
    assert f"the {other} workflow's fit ΔE00 max" in r.limitation()
    assert f"UsdPreviewSurface ({workflow} workflow): ΔE00 at" in r.limitation()
    stage = Usd.Stage.Open(str(r.path))
    (shader,) = (UsdShade.Shader(p) for p in stage.Traverse() if p.GetName() == "PreviewSurface")
    assert shader.GetInput("useSpecularWorkflow").Get() == (workflow == "specular")
    assert bool(shader.GetInput("specularColor")) == (workflow == "specular")
    assert r.material.model.name == {"specular": "usd_preview_specular"}.get(
        workflow, "usd_preview"
    )


def test_export_all_refuses_a_stem_that_leaves_the_folder(tmp_path: Path) -> None:
    """``stem="../x"`` wrote the exports beside the folder, outside the cleanup of a failure."""
    (tmp_path / "out").mkdir()
    for stem in ("../x", "a/b", "..", ""):
        with pytest.raises(GonioError, match="without a folder"):
            export_all(_ggx(), tmp_path / "out", stem=stem)
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["out"]


def test_export_all_of_a_long_name_writes_short_file_names(tmp_path: Path, monkeypatch) -> None:
    """A 300-character material name (a CxF sample's description) made file names over the
    file system's 255 bytes: ``--all`` failed with 'File name too long' and wrote nothing."""
    from gonio.export import targets

    name = "Perlglanz ✨ " * 25
    src = Material(get_model("ggx"), GGX, name=name, channels="srgb_linear")
    small = sample_material(src, theta_i=(10.0, 50.0), step=6.0)
    monkeypatch.setattr(targets, "source_table", lambda m, t=small: t)
    results = export_all(src, tmp_path)
    assert all(len(r.path.name.encode()) < 255 for r in results)
    gltf = next(r for r in results if r.target.name == "gltf")
    assert gltf.material.name == name  # the full name is inside the file
    stem = gltf.path.name.removesuffix("-gltf.gltf")
    assert len(stem.encode()) <= targets.STEM_BYTES and stem.startswith("Perlglanz___")


@pytest.mark.parametrize("seed", [1, 4, 6])
def test_the_one_to_one_film_fit_starts_from_the_fit_without_it(seed: int) -> None:
    """A film of the base's own index is invisible, so OpenPBR with it fixed can fit as well as
    without. From a random population alone the GA ended, at these seeds, at specular_ior 1
    (the dielectric lobe off, a third of a metal instead) with 9x the M2 and ΔE00 8.4, and the
    film was left out of the export; started from the fit without the film it is kept."""
    from gonio.export.target_fit import _best_fit

    film = {"kd": [0.05] * 3, "ks": [1.0] * 3, "alpha": 0.2, "d": 380.0, "eta_film": 1.5,
            "eta": 1.5, "kappa": 0.0}  # fmt: skip
    src = Material(get_model("thin_film"), film, name="film", channels="srgb_linear")
    table = sample_material(src, theta_i=(10.0, 50.0), step=6.0)
    fitted, notes = _best_fit(TARGETS["openpbr"], src, table, seed, None)
    assert "thin_film_thickness" in fitted.params, notes
    cost = fitted.provenance["cost"]  # the fit's M2
    assert cost < 2.5e-3, cost  # the invisible film's optimum is 2.09e-3, the trap 1.89e-2


def test_a_film_fit_is_chosen_by_what_its_file_draws(tmp_path: Path) -> None:
    """The refined OpenPBR film of this glass (``bench_export.py --film fitted``) ended 6e-8
    from the edge where MaterialX's metal film flips its phase (the base's index from its
    colour crossing the film's): scored ΔE00 3.0 in float64, it was written, and the file,
    rounded to float32, drew 27.6. Fits are now scored as written: the file draws what its
    note says it chose."""
    film = {"kd": [0.05] * 3, "ks": [1.0] * 3, "alpha": 0.15, "d": 400.0, "eta_film": 1.6,
            "eta": 1.5, "kappa": 0.0}  # fmt: skip
    src = Material(get_model("thin_film"), film, name="glass-film", channels="srgb_linear")
    r = export_to(src, "openpbr", tmp_path / "f.mtlx", film="fitted")
    row = r.row()
    # the two fits not written, as the note gives them (which is written is the engine's:
    # one to one on Dr.Jit LLVM, the refined film, 2.9 as written, on numpy float64)
    found = re.findall(r"(?:ΔE00 max|without the film) ([0-9.]+)", row["cannot_hold"])
    others = [float(v) for v in found]
    print(f"written ΔE00 max {row['dE00_max']:.2f}; note: {row['cannot_hold'][-120:]}")
    assert len(others) == 2, row["cannot_hold"]
    assert row["dE00_max"] <= min(others) + 0.05, row["cannot_hold"]
    assert row["dE00_max"] < 3.5  # the one-to-one film's 3.1, not the edge's 27.6
