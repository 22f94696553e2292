"""A study's figures (slices, Err bars), sphere renders and HTML report."""

from __future__ import annotations

import re
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from .colors import angle_table_html
from .data import material_spec, sample_table, subset_table
from .schema import SUBSETS, Study, Subset

__all__ = ["fitted_materials", "safe_name", "write_outputs"]


def fitted_materials(results: Mapping[str, Mapping[str, Any]]) -> dict[str, Any]:
    """Job name -> fitted :class:`~gonio.material.Material` of a set of job results."""
    from ..material import Material

    return {n: Material.from_dict(r["material"], f"job {n}") for n, r in results.items()}


def _evaluation_table(study: Study, out: Path, sample: str) -> Any:
    spec = study.samples[sample]
    ev = study.subsets[spec.evaluate]
    return subset_table(sample_table(spec, ev.data, out, lambda _m: None), ev, sample)


def _plot_subset(study: Study, sample: str) -> Subset:
    """What the slices figures show: the evaluation data, or the in-plane sweeps when the
    evaluation data are the full BRDF (scattered directions trace no curve)."""
    spec = study.samples[sample]
    ev = study.subsets[spec.evaluate]
    if ev.data == "full" and "in_plane" in spec.kinds():
        return SUBSETS["in-plane"]
    return ev


def _slices_name(sample: str, model: str, metric: str, variant: str) -> str:
    return safe_name(f"slices-{sample}-{model}-{metric}{variant.replace(' ', '-')}")


def _variant(rows: Sequence[Mapping[str, Any]]) -> Callable[[Mapping[str, Any]], str]:
    """Label suffix for optimiser/seed when a study has more than one of them."""
    many_opt = len({r["optimizer"] for r in rows}) > 1
    many_seed = len({r["seed"] for r in rows}) > 1

    def label(r: Mapping[str, Any]) -> str:
        parts = [r["optimizer"]] if many_opt else []
        if many_seed:
            parts.append(f"s{r['seed']}")
        return (" " + " ".join(parts)) if parts else ""

    return label


def _figures(
    study: Study,
    out: Path,
    rows: Sequence[Mapping[str, Any]],
    mats: Mapping[str, Any],
) -> list[Path]:
    from ..report.plots import plot_slices, save_figure

    fig_dir = out / "figures"
    fig_dir.mkdir(exist_ok=True)
    written: list[Path] = []
    channels = study.report.get("slices_channels", "G")
    for sample in study.samples:
        mine = [r for r in rows if r["sample"] == sample]
        if not mine:
            continue
        variant = _variant(mine)
        shown = _plot_subset(study, sample)
        spec = study.samples[sample]
        table = subset_table(sample_table(spec, shown.data, out, lambda _m: None), shown, sample)
        groups: dict[tuple[str, str, str], list[Mapping[str, Any]]] = {}
        for r in mine:
            groups.setdefault((r["model"], r["metric"], variant(r)), []).append(r)
        for (model, metric, var), grp in groups.items():
            fig, _ = plot_slices(
                table,
                [mats[r["job"]] for r in grp],
                labels=[study.subsets[r["subset"]].title for r in grp],
                channels=channels,
                title=f"{sample}: {model} fitted with {metric.upper()}{var} "
                f"(points: {shown.title})",
            )
            name = _slices_name(sample, model, metric, var)
            written += save_figure(fig, fig_dir / name, formats=("png",))
    for model in dict.fromkeys(r["model"] for r in rows):
        mine = [r for r in rows if r["model"] == model]
        variant = _variant(mine)
        err_title = f"Relative error (Eq. 12) of the {model} fits, by measurement set"
        written += _bars(study, fig_dir, f"err-{model}", mine, variant, "Err", title=err_title)
        coloured = [r for r in mine if r.get("dE00_mean") is not None]
        if coloured:  # none when no fit of the model has colour
            de_title = f"Mean per-sample \u0394E00 of the {model} fits, by measurement set"
            de_label = "mean \u0394E00 (CIEDE2000)"
            written += _bars(
                study, fig_dir, f"de00-{model}", coloured, variant, "dE00_mean",
                title=de_title, ylabel=de_label,
            )  # fmt: skip
    return written


def _bars(
    study: Study,
    fig_dir: Path,
    name: str,
    rows: Sequence[Mapping[str, Any]],
    variant: Callable[[Mapping[str, Any]], str],
    key: str,
    **labels: str,
) -> list[Path]:
    """``figures/NAME.png``: one bar of ``row[key]`` per fit, grouped by sample and
    measurement set (the Err figure, ``err-MODEL``, and the ΔE00 one, ``de00-MODEL``)."""
    from ..report.plots import plot_relative_errors, save_figure

    value = "Err" if key == "Err" else "dE00"
    bars = [
        {
            "sample": r["sample"],
            "subset": study.subsets[r["subset"]].title,
            "fit": f"{r['metric'].upper()}{variant(r)}",
            value: r[key],
        }
        for r in rows
    ]
    fig, _ = plot_relative_errors(bars, value=value, hue="fit", **labels)
    return save_figure(fig, fig_dir / safe_name(name), formats=("png",))


def _color_scores(result: Mapping[str, Any]) -> dict[str, Any]:
    """The job's ΔE00 mean/max for the report's summary table (``None``: no colour)."""
    color = result.get("color") or {}
    return {"dE00_mean": color.get("dE00_mean"), "dE00_max": color.get("dE00_max")}


def _render_list(study: Study, rows: Sequence[Mapping[str, Any]]) -> list[Mapping[str, Any]]:
    wanted = study.report.get("render_subsets")
    out = []
    for r in rows:
        subsets = wanted if wanted is not None else [study.samples[r["sample"]].evaluate]
        if r["subset"] in subsets:
            out.append(r)
    return out


def _renders(
    study: Study,
    out: Path,
    rows: Sequence[Mapping[str, Any]],
    mats: Mapping[str, Any],
    say: Callable[[str], None],
) -> dict[str, Path]:
    """One sphere render per fit of the render subsets, plus each sample's reference."""
    from ..material import load_material
    from ..render.images import render_materials, write_image

    size = int(study.report.get("render_width", 128))
    spp = int(study.report.get("render_spp", 16))
    folder = out / "renders"
    folder.mkdir(exist_ok=True)
    todo: list[tuple[str, Any]] = [(r["job"], mats[r["job"]]) for r in _render_list(study, rows)]
    for name, spec in study.samples.items():
        ref = spec.reference or material_spec(spec)
        if ref:
            todo.append((f"{name}--reference", load_material(ref)))
    paths: dict[str, Path] = {}
    for k, (name, mat) in enumerate(todo):
        path = folder / f"{name}.png"
        if not path.is_file():  # a finished material never changes, nor does its render
            say(f"rendering {k + 1}/{len(todo)}: {name}")
            img = render_materials([mat], scene="sphere", spp=spp, size=size).images[0]
            write_image(path, img)
        paths[name] = path
    return paths


def write_outputs(
    study: Study,
    out: Path,
    rows: Sequence[Mapping[str, Any]],
    results: Mapping[str, Mapping[str, Any]],
    *,
    render: bool | None = None,
    progress: Callable[[str], None] | None = None,
) -> tuple[Path, list[Path]]:
    """Figures (slices, Err bars), renders and the HTML report of a study's finished fits."""
    from ..report.html import FitEntry, ReportImage, write_report

    say = progress or (lambda _m: None)
    mats = fitted_materials(results)
    say("drawing figures")
    written = _figures(study, out, rows, mats)
    do_render = bool(study.report.get("renders", True)) if render is None else render
    renders = _renders(study, out, rows, mats, say) if do_render else {}
    written += list(renders.values())
    tables = {s: _evaluation_table(study, out, s) for s in {r["sample"] for r in rows}}
    entries = []
    for r in rows:
        res = results[r["job"]]
        images = [ReportImage("render (sphere)", renders[r["job"]])] if r["job"] in renders else []
        ref = renders.get(f"{r['sample']}--reference")
        if ref is not None and images:
            images.append(ReportImage(f"reference: {r['sample']}", ref))
        if _plot_subset(study, r["sample"]).name != study.samples[r["sample"]].evaluate:
            var = _variant([x for x in rows if x["sample"] == r["sample"]])(r)
            name = _slices_name(r["sample"], r["model"], r["metric"], var)
            fig = out / "figures" / f"{name}.png"
            if fig.is_file():
                images.append(ReportImage("in-plane slices of all subsets' fits", fig))
        entries.append(
            FitEntry(
                material=mats[r["job"]],
                table=tables[r["sample"]],
                label=f"{r['sample']} · {r['model']} · {r['metric'].upper()} · "
                f"{study.subsets[r['subset']].title} · {r['optimizer']} · seed {r['seed']}",
                sample=r["sample"],
                subset=study.subsets[r["subset"]].title,
                material_path=f"materials/{r['job']}.json",
                images=images,
                scores={**res["score"], **_color_scores(res)},
                history=res.get("history") or None,
            )
        )
    say("writing the report")
    figures = [p for pat in ("err-*.png", "de00-*.png", "slices-*.png")
               for p in sorted((out / "figures").glob(pat))]  # fmt: skip
    notes = [
        f"{len(rows)} fits of study {study.name!r}; M1, M2, Err and \u0394E00 are computed on "
        "each sample's evaluation data (column evaluated_on of err_table.csv).",
        "Figures: " + ", ".join(f"figures/{p.name}" for p in figures),
    ]
    inputs = [study.path] if study.path is not None else []
    report = write_report(
        entries,
        out_dir=out,
        title=study.title or f"gonio study {study.name}",
        render=False,
        inputs=inputs,
        notes=notes,
        sections=[angle_table_html(rows)],
    )
    written.append(report)
    return report, written


def safe_name(text: str) -> str:
    """A file-name safe version of ``text``."""
    return re.sub(r"[^A-Za-z0-9._=+-]+", "_", text)
