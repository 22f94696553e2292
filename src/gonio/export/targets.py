"""Export targets: fit the target's BRDF, write it with its library, read it back, score it.

``export_to(material, "gltf", "out.gltf")`` runs the whole chain:

1. the data: the material's source table (``provenance["data"]`` when that file exists), or
   dense in-plane samples of the material (:func:`source_table`);
2. fit the target's own BRDF (:mod:`gonio.export.brdfs`) to the data (:func:`gonio.fit.fit`,
   hybrid GA + LM under M2, seeded; a film or a variant chosen by :mod:`.target_fit`);
3. write the file with the target's library, read it back with that library;
4. score the **read-back** material against the data (M1, M2, Err) next to the source model's
   own score, and its colour against the source material at the ASTM E2194 geometries (ΔE00).

The ``mitsuba`` (gonio plugin scene) and ``brdf`` (BRDF Explorer) targets write the source
model itself (:func:`gonio.render.export.export_material`); they need no fit.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..atomic import outside_transaction, removing_new_files
from ..errors import GonioError
from ..material import Material, sample_material
from ..metrics import score
from ..models import Model
from ..samples import SampleTable, read_table, table_digest
from ..table_format import TABLE_SUFFIXES
from .brdfs import TARGET_MODELS
from .channels import converted_note, srgb_table
from .target_fit import FILM_MODES, _best_fit, _de00

log = logging.getLogger("gonio")

__all__ = [
    "TARGETS",
    "Target",
    "TargetResult",
    "export_all",
    "export_to",
    "source_table",
    "unsupported_targets",
]

FIT_THETA_I = (0.0, 15.0, 30.0, 45.0, 60.0)


@dataclass(frozen=True)
class Target:
    """One export target: its BRDF (None: the source model itself), writer, reader, limits."""

    name: str
    title: str
    suffix: str
    model: Model | None
    write: Callable[..., Path]  # (material, path, scene=, spp=, size=) -> path
    read: Callable[[Path], Material]
    cannot_hold: str
    #: the BRDFs the file can hold, when more than ``model``: (model, name, what it holds);
    #: each is fitted and the one closest to the source in ΔE00 written
    #: (:func:`.target_fit._variant_fit`)
    variants: tuple[tuple[Model, str, str], ...] = ()


@dataclass
class TargetResult:
    """What one export produced and how close the read-back material is to the data."""

    target: Target
    path: Path
    material: Material  # as read back from the file
    scores: dict[str, Any]
    source_scores: dict[str, Any]
    de00: dict[str, float]  # geometry name -> ΔE00 against the source material
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def worst_geometry(self) -> tuple[str, float]:
        name = max(self.de00, key=lambda k: self.de00[k])
        return name, self.de00[name]

    def limitation(self) -> str:
        """One sentence: what the target could not hold, with the worst ΔE00."""
        text = self.extra.get("cannot_hold", self.target.cannot_hold)
        if self.target.model is None:
            return f"{self.target.title}: {text}"
        g, v = self.worst_geometry
        return f"{self.target.title}: {text}: ΔE00 at {g} = {v:.1f}"

    def row(self) -> dict[str, Any]:
        d = np.array(list(self.de00.values()))
        g, v = self.worst_geometry
        return {
            "target": self.target.name,
            "file": str(self.path),
            "model": self.material.model.name,
            "M1": self.scores["M1"],
            "M2": self.scores["M2"],
            "Err": self.scores["Err"],
            "source_M1": self.source_scores["M1"],
            "source_M2": self.source_scores["M2"],
            "source_Err": self.source_scores["Err"],
            "dE00_mean": float(d.mean()),
            "dE00_max": float(v),
            "dE00_worst_geometry": g,
            "dE00": dict(self.de00),
            "cannot_hold": self.limitation(),
            **{k: self.extra[k] for k in ("variant", "variant_dE00_max") if k in self.extra},
            "parameters": self.material.params,
        }


# ------------------------------------------------------------------ the data
def source_table(material: Material) -> SampleTable:
    """The material's own data when its provenance names a readable table, else samples.

    The samples are in-plane sweeps at incidences :data:`FIT_THETA_I` with the retro slice,
    every 0.5 degree, of the material itself (:func:`gonio.material.sample_material`).
    """
    prov = material.provenance or {}
    data = prov.get("data")
    if isinstance(data, str) and Path(data).suffix.lower() in TABLE_SUFFIXES:
        table = _fitted_table(material, Path(data), prov.get("data_digest"))
        if table is not None:
            return table
    return sample_material(material, theta_i=FIT_THETA_I, step=0.5)


def _fitted_table(material: Material, data: Path, digest: Any) -> SampleTable | None:
    """The table the material was fitted to: ``data`` as recorded (a relative path from the
    material file's folder, or from the working folder for a material made in memory), else a
    file of its name beside the material; with a recorded ``data_digest``, only one holding
    the same numbers. ``None`` (and a warning saying why) when there is none."""
    here = Path(material.origin).parent if material.origin else None
    candidates = [data] if data.is_absolute() or here is None else [here / data]
    if here is not None:
        candidates.append(here / data.name)
    other = None
    for path in dict.fromkeys(candidates):
        if path.is_file():
            table = read_table(path)
            if digest is None or table_digest(table) == digest:
                return table
            other = path
    why = (
        f"{other} holds other numbers than the table it was fitted to"
        if other
        else f"its data table {data} is not found"
        + (f" (looked in {here})" if here is not None and not data.is_absolute() else "")
    )
    log.warning(f"{material.name}: {why}; the export fits the material's own samples instead")
    return None


# ------------------------------------------------------------------ targets
def _write_native(m: Material, p: Path, source: Material | None = None, **scene: Any) -> Path:
    from .mitsuba_native import write_native

    return write_native(m, p, **scene)


def _read_native(p: Path) -> Material:
    from .mitsuba_native import read_native

    return read_native(p)


def _write_gltf(m: Material, p: Path, source: Material | None = None, **scene: Any) -> Path:
    """The fit as glTF; a film fit (``gltf_pbr_iridescence``) carries its film itself."""
    from .gltf import write_gltf

    return write_gltf(m, p)


def _read_gltf(p: Path) -> Material:
    from .gltf import read_gltf

    return read_gltf(p)[0]


def _write_openpbr(m: Material, p: Path, source: Material | None = None, **scene: Any) -> Path:
    """The fit as OpenPBR; a film fit (``openpbr_surface_film``) carries its film itself."""
    from .openpbr import write_openpbr

    return write_openpbr(m, p)


def _read_openpbr(p: Path) -> Material:
    from .openpbr import read_openpbr

    return read_openpbr(p)


def _write_usd(
    m: Material,
    p: Path,
    source: Material | None = None,
    network: Material | None = None,
    **scene: Any,
) -> Path:
    """The UsdPreviewSurface fit, and as its OpenPBR MaterialX network ``network`` (the OpenPBR
    target's own fit, film included: :func:`export_to`) or else the preview fit mapped."""
    from .openpbr import from_usd_preview, openpbr_inputs
    from .usd import write_usd

    inputs = openpbr_inputs(network) if network is not None else from_usd_preview(m.params)
    return write_usd(m, p, openpbr=inputs)


def _read_usd(p: Path) -> Material:
    from .usd import read_usd

    return read_usd(p)[0]


def _write_plugin(m: Material, p: Path, source: Material | None = None, **scene: Any) -> Path:
    from ..render.export import export_material

    return export_material(m, p, **scene)


TARGETS: dict[str, Target] = {
    t.name: t
    for t in (
        Target(
            "mitsuba-native",
            "Mitsuba built-ins (blendbsdf of diffuse + roughconductor)",
            ".xml",
            TARGET_MODELS["mitsuba_blend"],
            _write_native,
            _read_native,
            "one GGX lobe with a grey conductor Fresnel and a Lambertian base, "
            "so no lobe shape beyond GGX and no colour shift with angle",
        ),
        Target(
            "gltf",
            "glTF 2.0 (+ KHR_materials_ior, KHR_materials_specular)",
            ".gltf",
            TARGET_MODELS["gltf_pbr"],
            _write_gltf,
            _read_gltf,
            "one GGX lobe with Schlick Fresnel (toward white at grazing) over Lambert, "
            "so no colour shift with angle",
        ),
        Target(
            "openpbr",
            "OpenPBR 1.1 / MaterialX (base + specular layer)",
            ".mtlx",
            TARGET_MODELS["openpbr_surface"],
            _write_openpbr,
            _read_openpbr,
            "one GGX lobe (exact dielectric or F82-tint metal Fresnel) over an albedo-scaled "
            "Lambertian base, so no lobe shape beyond GGX and no colour shift with angle",
        ),
        Target(
            "usd",
            "USD UsdPreviewSurface (+ OpenPBR MaterialX network)",
            ".usda",
            TARGET_MODELS["usd_preview"],
            _write_usd,
            _read_usd,
            "a GGX base lobe and a clear-coat lobe with Schlick Fresnel over Lambert, "
            "so no colour shift with angle",
            (
                (
                    TARGET_MODELS["usd_preview"],
                    "metallic workflow",
                    "useSpecularWorkflow = 0: a coloured specular only as a metal's, with a "
                    "metal's dark diffuse",
                ),
                (
                    TARGET_MODELS["usd_preview_specular"],
                    "specular workflow",
                    "useSpecularWorkflow = 1: specularColor is F0, F90 white, no metallic",
                ),
            ),
        ),
        Target(
            "mitsuba",
            "Mitsuba gonio plugin scene",
            ".xml",
            None,
            _write_plugin,
            lambda p: None,  # type: ignore[arg-type,return-value]
            "the source model itself (needs gonio's plugins to load)",
        ),
        Target(
            "brdf",
            "BRDF Explorer .brdf",
            ".brdf",
            None,
            _write_plugin,
            lambda p: None,  # type: ignore[arg-type,return-value]
            "the source model itself, as GLSL",
        ),
    )
}


def get_target(name: str) -> Target:
    try:
        return TARGETS[name]
    except KeyError:
        raise GonioError(f"unknown export target {name!r}; targets: {', '.join(TARGETS)}") from None


def export_to(
    material: Material,
    target: str,
    path: str | Path,
    *,
    table: SampleTable | None = None,
    seed: int = 1,
    scene: dict[str, Any] | None = None,
    fits: dict[str, Material] | None = None,
    film: str = "one-to-one",
) -> TargetResult:
    """Fit, write, read back and score one target (see the module docstring).

    ``scene``: ``scene``, ``spp``, ``size`` of the Mitsuba exports (:func:`build_scene`).
    ``fits``: a cache of target fits by model name (targets sharing a BRDF share the fit).
    ``film``: how a thin film reaches glTF / OpenPBR (:data:`FILM_MODES`, :func:`_best_fit`).
    """
    scene = scene or {}
    t = get_target(target)
    if film not in FILM_MODES:
        raise GonioError(f"film {film!r}: use one of {', '.join(FILM_MODES)}")
    if why := unsupported_targets(material).get(target):
        raise GonioError(f"{t.title} cannot hold {material.model.name}: {why}")
    path = Path(path)
    table = source_table(material) if table is None else table
    source_scores = score(material, table)
    srgb = srgb_table(material, table)  # Eq. EX.1 (raises here, before any file, if it cannot)
    if t.model is None:  # the model's own parameters, in the material's channels
        written = t.write(material, path, **scene)
        back, extra, data = material, {}, table
        if converted_note(material):
            how = "the plugin" if t.name == "mitsuba" else "the shader"
            extra["cannot_hold"] = (
                f"{t.cannot_hold}; its colours are {material.channels}: {how} converts them to "
                "linear sRGB (Eq. EX.1 as a 3×3)"
            )
    else:
        data = srgb  # the file's colours are linear sRGB
        fitted, extra = _best_fit(t, material, data, seed, fits, film)
        more = {}
        if t.name == "usd":  # its MaterialX network: the OpenPBR target's own fit
            more["network"], held = _usd_network(material, data, seed, fits, film, extra)
            extra["cannot_hold"] = f"{extra.get('cannot_hold', t.cannot_hold)}; {held}"
        with outside_transaction():  # the file must be in place to be read back
            written = t.write(fitted, path, source=material, **more, **scene)
        try:
            read = t.read(written)
        except BaseException:
            Path(written).unlink(missing_ok=True)
            raise
        back = Material(read.model, read.params, name=read.name, channels=data.channels)
        if note := converted_note(material):
            extra["cannot_hold"] = f"{extra.get('cannot_hold', t.cannot_hold)}; {note}"
    return TargetResult(
        target=t,
        path=written,
        material=back,
        scores=score(back, data),
        source_scores=source_scores,
        de00=_de00(material, back),
        extra=extra,
    )


def _usd_network(
    source: Material,
    table: SampleTable,
    seed: int,
    fits: dict | None,
    film: str,
    preview: dict[str, Any],
) -> tuple[Material, str]:
    """USD's OpenPBR MaterialX network: the OpenPBR target's own fit (its film too, chosen as
    for the ``.mtlx``), not the preview fit mapped; and the note's clause on it (its worst
    ΔE00; :meth:`TargetResult.limitation` appends the preview's own after "UsdPreviewSurface",
    named with its workflow from the preview's notes ``preview``)."""
    network, notes = _best_fit(TARGETS["openpbr"], source, table, seed, fits, film)
    g, v = max(_de00(source, network).items(), key=lambda kv: kv[1])
    held = notes.get("cannot_hold", TARGETS["openpbr"].cannot_hold)
    workflow = f" ({preview['variant']})" if "variant" in preview else ""
    return network, (
        f"MaterialX network: the OpenPBR target's own fit ({held}), ΔE00 at {g} = {v:.1f}; "
        f"UsdPreviewSurface{workflow}"
    )


def unsupported_targets(material: Material) -> dict[str, str]:
    """The targets that cannot hold ``material``'s model, each with why (one sentence). The
    BRDF Explorer needs the formula as GLSL: neural BRDFs and the models without a shader
    (:data:`gonio.render.glsl.SHADERS`: the thin film's Airy series, the colour tables) have
    none. The other targets hold every model, exactly or by a fit to their own BRDF."""
    from ..render.glsl import SHADERS

    model = material.model
    if getattr(model, "is_neural", False):
        return {"brdf": "a neural BRDF has no formula to write as GLSL"}
    if model.name not in SHADERS:
        return {"brdf": f"no GLSL for model {model.name!r} (GLSL: {', '.join(sorted(SHADERS))})"}
    return {}


STEM_BYTES = 120  #: the longest default stem (UTF-8): file names end at 255 bytes


def file_stem(name: str) -> str:
    """``name`` as the start of a file name: letters, digits, ``-`` and ``_`` kept, the rest
    ``_``, cut to :data:`STEM_BYTES` (the full name stays inside the files)."""
    stem = "".join(c if c.isalnum() or c in "-_" else "_" for c in name)
    while len(stem.encode()) > STEM_BYTES:
        stem = stem[:-1]
    return stem


def export_all(
    material: Material,
    folder: str | Path,
    *,
    seed: int = 1,
    stem: str | None = None,
    scene: dict[str, Any] | None = None,
    film: str = "one-to-one",
) -> list[TargetResult]:
    """Every target that can hold the material (:func:`unsupported_targets` names the
    others) into ``folder`` (``<stem>-<target><suffix>``), on one data table.

    All or nothing: when one target fails, the files this call added to ``folder`` (the
    exports and the scenes' assets) are removed again.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise GonioError(f"{folder}: not a folder")
    if stem is not None and (Path(stem).name != stem or stem in ("", ".", "..")):
        raise GonioError(f"stem {stem!r}: a file name's start, without a folder")
    stem = stem or file_stem(material.name)
    table = source_table(material)
    out = []
    fits: dict[str, Material] = {}
    skip = unsupported_targets(material)
    with removing_new_files(folder):  # the files and scene assets written here
        for name, t in TARGETS.items():
            if name in skip:
                continue
            path = folder / f"{stem}-{name}{t.suffix}"
            out.append(
                export_to(
                    material, name, path, table=table, seed=seed, scene=scene, fits=fits, film=film
                )
            )
    return out
