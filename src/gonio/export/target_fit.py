"""An export target's fit: its BRDF fitted to the data, and which fit is written.

Step 2 of :mod:`.targets`' chain (data -> **fit** -> write and read back -> score):
:func:`_fit` fits a target's own BRDF (:mod:`.brdfs`) to the data (hybrid GA + LM under M2,
seeded, cached per model across one ``export_all``); :func:`_best_fit` chooses what is
written when there is a choice -- a source's thin film held one to one, fitted near gonio's
(``film="fitted"``, :func:`_refine`) or left out (:data:`FILM_TARGETS`), and a target's
variants (USD's two workflows, :func:`_variant_fit`) -- the one closest to the source in ΔE00
at the worst ASTM E2194 geometry (:func:`_de00`), with a note giving the others' figures.
Floor 4 (export/).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

from ..material import Material
from ..models import Model

if TYPE_CHECKING:
    from ..samples import SampleTable
    from .targets import Target


def _refine(
    start: Material, table: SampleTable, seed: int, bounds: dict[str, tuple[float, float]]
) -> Material:
    """``start`` refined by Nelder-Mead (M2) with ``bounds`` in place of the model's (a local
    search; ``film="fitted"``)."""
    from ..fit import fit

    opts = {"metric": "m2", "optimizer": "nelder-mead", "seed": seed, "bounds": bounds}
    m = fit(table, model=start.model, x0=start.params, **opts).material
    return Material(
        m.model, m.params, name=start.name, channels=table.channels, provenance=m.provenance
    )


def _fit(
    model: Model,
    table: SampleTable,
    seed: int,
    name: str,
    cache: dict | None = None,
    fixed: dict[str, float] | None = None,
    x0: dict[str, Any] | None = None,
) -> Material:
    """The target's BRDF fitted to the data (hybrid, M2); ``fixed``: parameters held at a
    value (a source's film, written one to one); ``x0``: a start the GA's population holds."""
    from ..fit import fit

    if cache is not None and model.name in cache:
        return cache[model.name]
    bounds = {k: (v, v) for k, v in (fixed or {}).items()} or None
    result = fit(
        table,
        model=model,
        metric="m2",
        optimizer="hybrid",
        seed=seed,
        restarts=2,
        bounds=bounds,
        x0=x0,
    )
    m = result.material
    out = Material(m.model, m.params, name=name, channels=table.channels, provenance=m.provenance)
    if cache is not None:
        cache[model.name] = out
    return out


def _as_written(m: Material) -> Material:
    """``m`` with its parameters rounded to float32, as the target files hold them (read back,
    they are): a fit is scored as its file will draw it. OpenPBR's metal film flips its phase
    by pi where the base's index from its colour crosses the film's (MaterialX's rule,
    :mod:`.openpbr_film`); a refined film once ended 6e-8 from that edge, scored ΔE00 3.0 and
    was written, and its file, one float32 step across, drew ΔE00 27.6."""
    params = {
        k: np.asarray(v, dtype=np.float32).astype(np.float64).tolist() for k, v in m.params.items()
    }
    return Material(m.model, params, name=m.name, channels=m.channels)


def _de00(source: Material, test: Material) -> dict[str, float]:
    from ..color import compare_colors, material_colors

    ref = material_colors(source, "astm-e2194")
    got = material_colors(test, "astm-e2194")
    cmp = compare_colors(ref, got)
    return {g.name: float(v) for g, v in zip(ref.geometries, cmp.de00, strict=True)}


#: the targets whose files can hold a thin film: its parameters there (the target's names)
#: from gonio's film (thickness in nm, index), the target's lobe, how it evaluates the film
FILM_TARGETS: dict[str, tuple[Callable[[Any], dict[str, float]], str, str]] = {
    "gltf": (
        lambda f: {"iridescence_ior": f.ior, "iridescence_thickness": f.thickness_nm},
        "one GGX lobe over Lambert",
        "KHR_materials_iridescence (the extension's two orders with Schlick interfaces and no "
        "base extinction, against gonio's exact Airy series)",
    ),
    "openpbr": (
        lambda f: {
            "thin_film_weight": 1.0,
            "thin_film_thickness": f.thickness_nm / 1000.0,  # OpenPBR: micrometres
            "thin_film_ior": f.ior,
        },
        "one GGX lobe over an albedo-scaled Lambertian base",
        "thin_film_* (as MaterialX's open_pbr_surface evaluates it: two orders, exact "
        "interfaces, a metal's index from its colour)",
    ),
}


def _film_model(t: Target) -> Model:
    """The target's BRDF with its own film (:mod:`.gltf_iridescence`, :mod:`.openpbr_film`)."""
    from .gltf_iridescence import GltfIridescence
    from .openpbr_film import OpenPBRFilm

    return {"gltf": GltfIridescence, "openpbr": OpenPBRFilm}[t.name]()


FILM_MODES = ("one-to-one", "fitted")  #: how a source's thin film reaches a film target


#: ``film="fitted"``: the film's thickness and index searched within these factors / offsets
#: of gonio's (the targets draw a film differently; a wider range jumps interference orders)
FITTED_THICKNESS, FITTED_IOR = (0.8, 1.25), 0.3


def _best_fit(
    t: Target,
    source: Material,
    table: SampleTable,
    seed: int,
    fits: dict | None,
    film_mode: str = "one-to-one",
) -> tuple[Material, dict[str, Any]]:
    """The target's fit, and notes. A source with a thin film
    (:func:`gonio.export.thin_film.thin_film_of`) is fitted for a target that can hold one
    (:data:`FILM_TARGETS`) twice: with the film one to one (held fixed, the rest fitted) and
    without; ``film_mode="fitted"`` adds a third fit, the one-to-one fit refined by
    Nelder-Mead with the film's thickness and index free near gonio's (:data:`FITTED_THICKNESS`,
    :data:`FITTED_IOR`; a global search there found other interference orders with a lower
    M2 but a worse ΔE00). The one closest to the source in ΔE00 (worst E2194 geometry) is
    written, and the note says which and gives the others' figures."""
    from .thin_film import thin_film_of

    assert t.model is not None
    plain, notes = _variant_fit(t, source, table, seed, fits)
    film = thin_film_of(source.model.name, source.params) if t.name in FILM_TARGETS else None
    if film is None:
        return plain, notes
    to_params, lobe, how = FILM_TARGETS[t.name]
    model = _film_model(t)
    one = to_params(film)
    # started from the fit without the film: alone, the GA ended in half the seeds at
    # specular_ior 1 (the dielectric lobe off, a third metal) at 9x the M2 (the test below)
    start = dict(plain.params) | one
    found = {"one to one": _fit(model, table, seed, source.name, fits, fixed=one, x0=start)}
    if film_mode == "fitted":
        found["fitted"] = _refine(found["one to one"], table, seed, _film_ranges(model, one))
    worst = {k: max(_de00(source, _as_written(m)).values()) for k, m in found.items()}
    plain_worst = max(_de00(source, _as_written(plain)).values())
    what = (
        f"the film as {how}, thickness {film.thickness_nm:.4g} nm and index {film.ior:.4g} "
        "one to one"
    )
    fitted = ""
    if "fitted" in found:
        held = ", ".join(
            f"{k} {float(found['fitted'].params[k]):.4g}" for k in one if "weight" not in k
        )
        if worst["fitted"] < min(worst["one to one"], plain_worst):
            note = (
                f"{lobe}, with the film as {how}, fitted: {held} (gonio's film: thickness "
                f"{film.thickness_nm:.4g} nm, index {film.ior:.4g}); one to one ΔE00 max "
                f"{worst['one to one']:.1f}, without the film {plain_worst:.1f}"
            )
            return found["fitted"], {"cannot_hold": note + film.spread_note()}
        fitted = f"; the film fitted ({held}): ΔE00 max {worst['fitted']:.1f}"
    if worst["one to one"] <= plain_worst:
        note = f"{lobe}, with {what}; without it ΔE00 max {plain_worst:.1f}{fitted}"
        return found["one to one"], {"cannot_hold": note + film.spread_note()}
    note = (
        f"{t.cannot_hold}; {what} was left out: with it ΔE00 max {worst['one to one']:.1f}, "
        f"without it {plain_worst:.1f}{fitted}"
    )
    return plain, {"cannot_hold": note}


def _variant_fit(
    t: Target, source: Material, table: SampleTable, seed: int, fits: dict | None
) -> tuple[Material, dict[str, Any]]:
    """The target's fit; for a target with :attr:`Target.variants` (USD's two workflows) each
    variant's fit, the one closest to the source in ΔE00 (worst E2194 geometry, as
    :func:`_best_fit` chooses a film; a tie keeps the first) with notes that name it
    (``variant``: its name; ``variant_dE00_max``: each one's worst ΔE00) and give the others'
    figures."""
    assert t.model is not None
    if not t.variants:
        return _fit(t.model, table, seed, name=source.name, cache=fits), {}
    found = [_fit(m, table, seed, name=source.name, cache=fits) for m, _, _ in t.variants]
    worst = [max(_de00(source, m).values()) for m in found]
    best = int(np.argmin(worst))
    others = "; ".join(
        f"the {name}'s fit ΔE00 max {v:.1f}"
        for k, ((_, name, _), v) in enumerate(zip(t.variants, worst, strict=True))
        if k != best
    )
    _, name, what = t.variants[best]
    note = f"{t.cannot_hold}; written in the {name} ({what}); {others}"
    each = {v[1]: w for v, w in zip(t.variants, worst, strict=True)}
    return found[best], {"cannot_hold": note, "variant": name, "variant_dE00_max": each}


def _film_ranges(model: Model, one: dict[str, float]) -> dict[str, tuple[float, float]]:
    """Search ranges of ``film="fitted"`` around the one-to-one values, within the bounds."""
    out = {}
    for k, v in one.items():
        p = model.parameter(k)
        if "weight" in k:
            lo, hi = v, v
        elif "thickness" in k:
            lo, hi = FITTED_THICKNESS[0] * v, FITTED_THICKNESS[1] * v
        else:
            lo, hi = v - FITTED_IOR, v + FITTED_IOR
        out[k] = (max(lo, p.lower), min(hi, p.upper))
    return out
