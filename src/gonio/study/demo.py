"""The built-in study and the demo, on data that ship with gonio (nothing to download).

* :func:`builtin_study` -- the structure of the paper's results (Sects. 3.3.3, 4, 5) on two
  measured materials through their neural BRDFs (MERL gold-metallic-paint, sample ``gold``;
  the colour-changing RGL cc-ibiza-sunset, sample ``blue-green``; captured with ``gonio
  simulate`` on the paper's rig and measured) plus GCMS-like data of the same
  samples (:func:`gonio.sources.spectral.synthetic_gcms`), and blue metallic paint as a
  MERL-format file tabulated from its neural BRDF: the subset table (θL = 0 / {0, −40} / all /
  GCMS × M1 / M2, ABC with the GA), Lafortune (Nelder–Mead) against ABC, and in-plane against
  full BRDF for blue metallic paint; and a goniochromatic part on the same captures
  (per-channel lobes ``abc_rgb`` / ``ggx_rgb``, ``thin_film``, colour tables ``ggx_table`` /
  ``ggx_table2`` / ``ggx_table2f``; M2, hybrid). ``src/gonio/study/builtin/study.toml``.
* :func:`demo_study` -- ``gonio demo``: capture -> measure -> fit (ABC with the GA, Lafortune
  with Nelder–Mead, M1 and M2; ``abc_rgb``, ``thin_film``, ``ggx_table2`` and ``ggx_table2f``
  with M2) -> render -> report for the two print samples. ``src/gonio/study/builtin/demo.toml``.

Every fit of a sample made from a material is also judged by ΔE00 at the ASTM E2194
geometries against that material (:mod:`gonio.study.colors`), extrapolated ones marked.

Inputs that are generated rather than shipped (the 35 MB MERL file, the GCMS files) are
written once into ``OUT/inputs/``; paths starting with ``@output/`` in the built-in study
files point there.
"""

from __future__ import annotations

import os
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ..errors import GonioError
from .schema import Study, parse_study

__all__ = ["BUILTIN_DIR", "builtin_study", "demo_study", "prepare_inputs"]

BUILTIN_DIR = Path(__file__).with_name("builtin")
OUTPUT_PREFIX = "@output/"
GCMS_NOISE = 0.01  # relative noise of the synthetic GCMS spectra
GCMS_SAMPLES = {"gold": "gold.json", "blue-green": "blue-green.json"}
BMP = "blue-metallic-paint"

# --quick: small images, populations and renders (the test suite's end-to-end run)
QUICK_FIT = {"population": 24, "max_generations": 25, "stall_generations": 10}
QUICK_SIMULATE = {"width": 240, "height": 160, "spp": 8}
QUICK_REPORT = {"render_width": 64, "render_spp": 4}


def _substitute(obj: Any, out: Path) -> Any:
    if isinstance(obj, str) and obj.startswith(OUTPUT_PREFIX):
        return str(out / obj[len(OUTPUT_PREFIX) :])
    if isinstance(obj, Mapping):
        return {k: _substitute(v, out) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_substitute(v, out) for v in obj]
    return obj


def prepare_inputs(out: Path, names: set[str]) -> None:
    """Write the generated inputs the built-in study files refer to (once; atomic files)."""
    from ..material import load_material

    inputs = out / "inputs"
    inputs.mkdir(parents=True, exist_ok=True)
    for sample, material in GCMS_SAMPLES.items():
        path = inputs / f"{sample}-gcms.npz"
        if path.name in names and not path.is_file():
            from ..sources.spectral import synthetic_gcms

            mat = load_material(BUILTIN_DIR / material)
            synthetic_gcms(mat, noise=GCMS_NOISE, seed=1).write(path)
    path = inputs / f"{BMP}.binary"
    if path.name in names and not path.is_file():
        from ..sources.merl import write_merl

        write_merl(load_material(f"nbrdf:{BMP}"), path)


def _load(name: str, out: str | os.PathLike[str], overrides: Mapping[str, Any] | None) -> Study:
    path = BUILTIN_DIR / name
    d = tomllib.loads(path.read_text())
    for key, value in (overrides or {}).items():
        if isinstance(value, Mapping) and isinstance(d.get(key), Mapping):
            d[key] = {**d[key], **value}
        else:
            d[key] = value
    out = Path(out).resolve()
    if out.exists() and not out.is_dir():
        raise GonioError(f"{out}: exists and is not a folder")
    d = _substitute(d, out)
    wanted = {
        Path(v).name
        for s in d.get("sample", [])
        for k, v in s.items()
        if isinstance(v, str) and v.startswith(str(out / "inputs"))
    }
    prepare_inputs(out, wanted)
    return parse_study(d, BUILTIN_DIR, str(path), path)


def builtin_study(out: str | os.PathLike[str], overrides: Mapping[str, Any] | None = None) -> Study:
    """The built-in study (``builtin/study.toml``), its generated inputs in ``out/inputs``."""
    return _load("study.toml", out, overrides)


def demo_study(out: str | os.PathLike[str], quick: bool = False) -> Study:
    """The demo (``builtin/demo.toml``); ``quick`` shrinks images, GA and renders."""
    overrides: dict[str, Any] = {}
    if quick:
        overrides = {"fit": QUICK_FIT, "report": QUICK_REPORT, "name": "demo-quick"}
    study = _load("demo.toml", out, overrides)
    if quick:
        study.fits = [
            type(f)(
                **{**f.__dict__, "options": {**f.options, **QUICK_FIT, "starts": 1, "restarts": 1}}
            )
            for f in study.fits
        ]
        for name, spec in list(study.samples.items()):
            options = {
                **spec.options,
                "simulate": {**spec.options.get("simulate", {}), **QUICK_SIMULATE},
            }
            study.samples[name] = type(spec)(**{**spec.__dict__, "options": options})
    return study
