"""Sample data of a study: each sample's tables, prepared once and cached in ``DIR/data/``.

A sample's data of one kind (``capture``, ``gcms``, ``in_plane``, ``full``) come from a
simulated capture (simulate -> measure), a rig, a table, a MERL file, a GCMS file or a neural
BRDF; :func:`sample_table` computes them once and caches them under a fingerprint of the
sample's settings and the contents of its input files.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from ..atomic import atomic_write, json_default
from ..backend import warn_once
from ..build import build_digest
from ..errors import GonioError
from ..samples import table_digest
from .schema import CAPTURE_POINTS, FULL_POINTS, SampleSpec, Subset

__all__ = [
    "BUILTIN_RIG",
    "data_fingerprint",
    "file_digest",
    "full_directions",
    "input_digests",
    "input_files",
    "json_digest",
    "material_spec",
    "sample_table",
    "simulate_capture",
    "subset_table",
    "table_digest",
    "write_if_changed",
]


def material_spec(spec: SampleSpec) -> str | None:
    """The material spec of a simulated / neural sample (``None`` for measured data)."""
    if spec.source == "simulate":
        return spec.path
    if spec.source == "nbrdf":
        return spec.path if ":" in spec.path else f"nbrdf:{spec.path}"
    return None


def _brdf_of(spec: SampleSpec) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    """``fr(wi, wo) -> (N, 3)`` of a MERL file, neural BRDF or simulated material."""
    if spec.source == "merl":
        from ..sources.merl import read_merl

        return read_merl(spec.path).evaluate
    from ..material import load_material

    return load_material(material_spec(spec) or spec.path).evaluate


def _table_of(
    fr: Callable[..., np.ndarray], wi: np.ndarray, wo: np.ndarray, source: str, **kwargs: Any
) -> Any:
    """Sample table of ``fr`` at direction pairs; cells without data (NaN, negative: MERL
    holes) are kept with ``valid = 0``."""
    from ..samples import SampleTable

    rgb = np.asarray(fr(wi, wo), dtype=np.float64)
    valid = np.isfinite(rgb).all(axis=1) & (np.nan_to_num(rgb, nan=-1.0) >= 0).all(axis=1)
    rgb = np.where(valid[:, None], rgb, 0.0)
    meta = {"source": source, "channels": "model_rgb"}
    return SampleTable.from_vectors(wi, wo, rgb, valid=valid, meta=meta, **kwargs)


def _capture_table(spec: SampleSpec, fr: Callable[..., np.ndarray]) -> Any:
    """The BRDF at the paper's cylinder capture geometry (theta_L = 0, -20, -30, -40)."""
    from ..samples import PAPER_THETA_L, capture_geometry

    points = int(spec.options.get("capture_points", CAPTURE_POINTS))
    wi, wo, tl = capture_geometry(PAPER_THETA_L, points=points)
    where = f"{spec.source} {spec.path} at the cylinder capture geometry"
    return _table_of(fr, wi, wo, where, theta_l=tl)


def _in_plane_table(spec: SampleSpec, fr: Callable[..., np.ndarray]) -> Any:
    """Goniometer in-plane sweeps (theta_i = 0, 20, 30, 40 and the retro slice)."""
    from ..samples import in_plane_sweeps

    step = float(spec.options.get("in_plane_step", 1.0))
    wi, wo, tl, retro = in_plane_sweeps(step=step)
    where = f"{spec.source} {spec.path}, in-plane sweeps"
    return _table_of(fr, wi, wo, where, theta_l=tl, extra={"retro": retro})


def full_directions(n: int, seed: int = 0, min_cos: float = 0.05) -> tuple[np.ndarray, np.ndarray]:
    """``n`` direction pairs spread uniformly over both hemispheres (cos >= ``min_cos``)."""
    rng = np.random.default_rng(seed)

    def hemi(m: int) -> np.ndarray:
        z = rng.uniform(min_cos, 1.0, m)
        phi = rng.uniform(0.0, 2.0 * np.pi, m)
        r = np.sqrt(1.0 - z * z)
        return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)

    return hemi(n), hemi(n)


def _full_table(spec: SampleSpec, fr: Callable[..., np.ndarray]) -> Any:
    """The full (out-of-plane) BRDF at ``full_points`` uniformly spread direction pairs."""
    wi, wo = full_directions(int(spec.options.get("full_points", FULL_POINTS)))
    return _table_of(fr, wi, wo, f"{spec.source} {spec.path}, full BRDF ({len(wi)} directions)")


BUILTIN_RIG = Path(__file__).with_name("builtin") / "rig.toml"


def simulate_capture(
    material: str,
    capture_dir: Path,
    template: str | os.PathLike[str] | None = None,
    **options: Any,
) -> Path:
    """Render the captures of rig ``template`` (default: the built-in paper rig) for
    ``material`` with Mitsuba (what ``gonio simulate`` does); returns the new rig file.

    ``options`` are :class:`gonio.measure.simulate.SimulateOptions` fields (width, height,
    spp, noise, ...).
    """
    from ..measure.rig import load_rig
    from ..measure.simulate import SimulateOptions, load_bsdf_spec, simulate

    try:
        opts = SimulateOptions(**options)
    except TypeError as exc:
        raise GonioError(f"simulate options: {exc}") from None
    rig = load_rig(template or BUILTIN_RIG, check_files=False)
    bsdf, label = load_bsdf_spec(material)
    return simulate(rig, bsdf, capture_dir, opts, label=label)


def _measured_table(spec: SampleSpec, work: Path, progress: Callable[[str], None]) -> Any:
    """Capture data of a rig / simulated sample: simulate (if asked), then measure."""
    from ..measure.extract import measure_rig
    from ..measure.rig import load_rig

    rig = Path(spec.path)
    if spec.source == "simulate":
        capture_dir = work / "captures" / spec.name
        done = capture_dir / "rig.toml"
        if done.is_file():
            rig = done
        else:
            progress(f"simulating the capture of {spec.name}")
            capture_dir.mkdir(parents=True, exist_ok=True)
            options = dict(spec.options.get("simulate", {}))
            rig = simulate_capture(spec.path, capture_dir, spec.template, **options)
    progress(f"measuring {spec.name}")
    table = measure_rig(load_rig(rig), **dict(spec.options.get("measure", {}))).table
    table.meta = {**table.meta, "sample": spec.name}
    return table


def _gcms_table(spec: SampleSpec) -> Any:
    from ..color.characterisation import spectral_to_rgb
    from ..sources.spectral import read_spectral_table

    options = dict(spec.options.get("gcms", {}))
    return spectral_to_rgb(read_spectral_table(str(spec.gcms)), **options)


def sample_table(spec: SampleSpec, kind: str, work: Path, progress: Callable[[str], None]) -> Any:
    """The sample table of one data kind of one sample (computed once, cached in ``work/data``).

    The cache records a fingerprint of the sample's settings and of the *contents* of its input
    files (:func:`input_digests`): a cache made from other settings or from an input file that
    has changed since is never reused (:class:`GonioError` naming the file).
    """
    from ..samples import read_table

    cache = work / "data" / f"{spec.name}.{kind}.npz"
    inputs = input_digests(spec, kind, work / "data" / DIGEST_CACHE)
    fp = data_fingerprint(spec, kind, inputs)
    if cache.is_file():
        table = read_table(cache)
        if table.meta.get("gonio_study_data") != fp:
            why = _what_changed(spec, table.meta, inputs)
            raise GonioError(
                f"{cache}: {why}; use a new output folder "
                "(finished data and results are never overwritten)"
            )
        if table.meta.get("gonio_build") != build_digest():
            warn_once(
                f"study-data-build:{cache.parent}",
                f"{cache.parent}: sample data made by another gonio build (e.g. {cache.name}) "
                "are reused; a new output folder makes them again with this one",
            )
        return table
    if kind == "gcms":
        table = _gcms_table(spec)
    elif kind == "capture" and spec.source in ("rig", "simulate"):
        table = _measured_table(spec, work, progress)
    elif kind == "capture" and spec.source == "table":
        table = read_table(spec.path)
    else:
        progress(f"sampling {spec.name} ({kind})")
        fr = _brdf_of(spec)
        build = {"capture": _capture_table, "in_plane": _in_plane_table, "full": _full_table}[kind]
        table = build(spec, fr)
    table.meta = {
        **table.meta,
        "sample": spec.name,
        "gonio_study_data": fp,
        "gonio_study_inputs": inputs,
        "gonio_build": build_digest(),
    }
    cache.parent.mkdir(parents=True, exist_ok=True)
    table.write(cache)
    return table


def _what_changed(spec: SampleSpec, meta: dict[str, Any], inputs: dict[str, str]) -> str:
    old = meta.get("gonio_study_inputs")
    if isinstance(old, dict):
        for path, digest in inputs.items():
            if old.get(path) not in (None, digest):
                return f"input file {path} of sample {spec.name!r} has changed since it was made"
        if set(old) != set(inputs):
            return f"the input files of sample {spec.name!r} have changed since it was made"
    return f"made from other settings or inputs of sample {spec.name!r}"


def write_if_changed(path: Path, data: str | bytes) -> bool:
    """Write ``data`` atomically unless ``path`` already holds exactly it; True if written."""
    raw = data.encode() if isinstance(data, str) else data
    if path.is_file() and path.read_bytes() == raw:
        return False
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_write(path, "wb") as fh:
        fh.write(raw)
    return True


def json_digest(obj: Any) -> str:
    return hashlib.sha256(
        json.dumps(obj, sort_keys=True, default=json_default).encode()
    ).hexdigest()[:16]


#: Where a study keeps the content digests of its input files (size + mtime shortcut).
DIGEST_CACHE = "input_digests.json"


def input_files(spec: SampleSpec, kind: str) -> list[Path]:
    """The files a sample's data of one kind are made from: the table / MERL / material /
    neural BRDF file, the rig file and every photograph it names, the GCMS file."""
    if kind == "gcms":
        return [Path(str(spec.gcms))]
    files = [Path(p) for p in (spec.path, spec.template) if p and Path(p).is_file()]
    if spec.source == "rig":
        from ..measure.rig import load_rig

        for cap in load_rig(spec.path, check_files=False).captures:
            files += [p for p in (cap.sample, cap.white, cap.dark, cap.white_dark) if p]
    return list(dict.fromkeys(f.resolve() for f in files))


def file_digest(path: Path, known: dict[str, Any]) -> str:
    """SHA-256 of a file's bytes; ``known`` (path -> size, mtime_ns, sha256) is the shortcut:
    a file of unchanged size and mtime is not read again."""
    try:
        st = path.stat()
    except OSError as exc:
        raise GonioError(f"{path}: cannot read input file ({exc.strerror})") from None
    entry = known.get(str(path))
    if (
        isinstance(entry, dict)
        and entry.get("size") == st.st_size
        and entry.get("mtime_ns") == st.st_mtime_ns
    ):
        return str(entry["sha256"])
    h = hashlib.sha256()
    try:
        with path.open("rb") as fh:
            for block in iter(lambda: fh.read(1 << 20), b""):
                h.update(block)
    except OSError as exc:
        raise GonioError(f"{path}: cannot read input file ({exc.strerror})") from None
    known[str(path)] = {"size": st.st_size, "mtime_ns": st.st_mtime_ns, "sha256": h.hexdigest()}
    return h.hexdigest()


def input_digests(spec: SampleSpec, kind: str, cache: Path | None = None) -> dict[str, str]:
    """``{path: sha256}`` of :func:`input_files`; ``cache`` (JSON) keeps the digests between
    runs so that unchanged files (same size and mtime) are not hashed again."""
    known: dict[str, Any] = {}
    if cache is not None and cache.is_file():
        try:
            loaded = json.loads(cache.read_text())
            known = loaded if isinstance(loaded, dict) else {}
        except (OSError, ValueError):
            known = {}
    before = json.dumps(known, sort_keys=True)
    out = {str(p): file_digest(p, known) for p in input_files(spec, kind)}
    if cache is not None and json.dumps(known, sort_keys=True) != before:
        write_if_changed(cache, json.dumps(known, indent=1, sort_keys=True) + "\n")
    return out


def data_fingerprint(spec: SampleSpec, kind: str, inputs: dict[str, str] | None = None) -> str:
    """What a sample's data of one kind depend on: its source and options, and the contents
    of its input files (``inputs``, default :func:`input_digests` without a cache)."""
    inputs = input_digests(spec, kind) if inputs is None else inputs
    settings = {k: v for k, v in spec.__dict__.items() if k != "evaluate"}
    return json_digest({"kind": kind, **settings, "inputs": inputs})


def subset_table(table: Any, subset: Subset, origin: str) -> Any:
    """The rows of ``table`` a subset fits (theta_L selection for capture data)."""
    if subset.theta_l is None:
        return table
    try:
        out = table.subset_theta_l(list(subset.theta_l))
    except GonioError as exc:
        raise GonioError(f"{origin}: subset {subset.name!r}: {exc}") from None
    if len(out) == 0 or not out.mask.any():
        have = ", ".join(f"{v:g}" for v in table.theta_l_values()) or "none"
        raise GonioError(
            f"{origin}: subset {subset.name!r}: no samples at θL = "
            f"{list(subset.theta_l)} (the data have θL = {have})"
        )
    return out
