"""The study file (docs/study.md): its schema, parsed and validated in one pass.

:func:`load_study` reads a TOML study file and :func:`parse_study` validates the mapping:
missing files, unknown models, metrics, optimisers, subsets, fit options or keys, a subset a
sample has no data for and duplicate job names are each one :class:`~gonio.errors.GonioError`
naming the file and the key, before anything runs or is written.
"""

from __future__ import annotations

import os
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import GonioError
from .batch import NAME_RE
from .options import (
    _check_fit_options,
    _check_fit_values,
    _check_keys,
    _check_report,
    _check_sample_options,
    _err,
)

__all__ = [
    "DATA_KINDS",
    "SUBSETS",
    "FitSpec",
    "SampleSpec",
    "Study",
    "Subset",
    "load_study",
    "parse_study",
]

#: What a subset fits: ``capture`` (the rig's / table's / a BRDF's capture-geometry samples,
#: selectable by theta_L), ``gcms`` (goniospectrophotometer file), ``in_plane`` (goniometer
#: in-plane sweeps of a MERL / neural BRDF), ``full`` (the full BRDF, sampled).
DATA_KINDS = ("capture", "gcms", "in_plane", "full")
SAMPLE_SOURCES = ("simulate", "rig", "table", "merl", "nbrdf")
FULL_POINTS = 6000
CAPTURE_POINTS = 600


@dataclass(frozen=True)
class Subset:
    """A named measurement set: a data kind and, for ``capture``, the theta_L (deg) to keep."""

    name: str
    data: str = "capture"
    theta_l: tuple[float, ...] | None = None
    label: str = ""

    @property
    def title(self) -> str:
        if self.label:
            return self.label
        if self.data == "capture":
            if self.theta_l is None:
                return "θL = all"
            inner = ", ".join(f"{v:g}°" for v in self.theta_l)
            return f"θL = {inner}" if len(self.theta_l) == 1 else f"θL = {{{inner}}}"
        return {"gcms": "GCMS", "in_plane": "in-plane", "full": "full BRDF"}[self.data]


#: Built-in subsets (the paper's measurement sets, Sect. 3.3.3).
SUBSETS: dict[str, Subset] = {
    s.name: s
    for s in (
        Subset("theta0", "capture", (0.0,)),
        Subset("theta0-40", "capture", (0.0, -40.0)),
        Subset("all", "capture", None),
        Subset("gcms", "gcms"),
        Subset("in-plane", "in_plane"),
        Subset("full", "full"),
    )
}


@dataclass(frozen=True)
class SampleSpec:
    """One sample and where its data come from (paths absolute)."""

    name: str
    source: str  # one of SAMPLE_SOURCES
    path: str  # file path, material spec (simulate) or neural BRDF name
    gcms: str | None = None
    evaluate: str = "all"
    options: Mapping[str, Any] = field(default_factory=dict)
    reference: str | None = None  # material spec rendered as the sample's reference
    template: str | None = None  # simulate: the rig file whose captures are rendered

    def kinds(self) -> set[str]:
        """The data kinds this sample can provide."""
        out = {"capture"}
        if self.gcms:
            out.add("gcms")
        if self.source in ("merl", "nbrdf", "simulate"):
            out |= {"in_plane", "full"}
        return out


@dataclass(frozen=True)
class FitSpec:
    """One combination: the job that fits it."""

    sample: str
    model: str
    metric: str
    subset: str
    optimizer: str
    seed: int
    options: Mapping[str, Any] = field(default_factory=dict)

    @property
    def name(self) -> str:
        parts = (self.sample, self.model, self.metric, self.subset, self.optimizer)
        return "--".join(parts) + f"--s{self.seed}"


@dataclass
class Study:
    """A validated study: its samples, subsets, combinations and report options."""

    name: str
    path: Path | None
    samples: dict[str, SampleSpec]
    subsets: dict[str, Subset]
    fits: list[FitSpec]
    report: dict[str, Any] = field(default_factory=dict)
    workers: int = 2
    scheduler: str | None = None
    title: str = ""


# =============================================================================== parsing
_TOP_KEYS = {
    "name",
    "title",
    "seeds",
    "workers",
    "scheduler",
    "fit",
    "subsets",
    "sample",
    "fits",
    "report",
}
_SAMPLE_KEYS = {"name", *SAMPLE_SOURCES, "gcms", "evaluate", "reference", "options"}
_GROUP_KEYS = {"samples", "models", "metrics", "optimizers", "subsets", "seeds", "fit"}


def _str_list(v: Any, origin: str, where: str) -> list[str]:
    if isinstance(v, str):
        v = [v]
    if not isinstance(v, list) or not v or not all(isinstance(s, str) and s for s in v):
        raise _err(origin, where, f"expected a non-empty list of names, got {v!r}")
    return list(v)


def _seed_list(v: Any, origin: str, where: str) -> list[int]:
    if isinstance(v, int) and not isinstance(v, bool):
        v = [v]
    if (
        not isinstance(v, list)
        or not v
        or not all(isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in v)
    ):
        raise _err(origin, where, f"seeds must be a non-empty list of integers >= 0, got {v!r}")
    return list(v)


def known_optimizers() -> tuple[str, ...]:
    """Optimiser names the fit engine accepts."""
    from ..fit import OPTIMIZERS

    return tuple(OPTIMIZERS)


def _resolve_path(base: Path, p: str, origin: str, where: str, *, must_exist: bool = True) -> str:
    path = Path(p).expanduser()
    if not path.is_absolute():
        path = base / path
    if must_exist and not path.exists():
        raise _err(origin, where, f"no such file {str(path)!r}")
    return str(path)


def _parse_subsets(d: Any, origin: str) -> dict[str, Subset]:
    subsets = dict(SUBSETS)
    if d is None:
        return subsets
    if not isinstance(d, Mapping):
        raise _err(origin, "[subsets]", "expected a table of subsets")
    for name, spec in d.items():
        where = f"subsets.{name}"
        if not NAME_RE.match(name) or "--" in name:
            raise _err(origin, where, "a subset name uses letters, digits and . _ = + - only")
        if isinstance(spec, list):
            spec = {"data": "capture", "theta_l": spec}
        if not isinstance(spec, Mapping):
            raise _err(origin, where, "expected {data = ..., theta_l = [...]} or a θL list")
        _check_keys(spec, {"data", "theta_l", "label"}, origin, where)
        data = spec.get("data", "capture")
        if data not in DATA_KINDS:
            raise _err(origin, where, f"unknown data {data!r} (use {', '.join(DATA_KINDS)})")
        tl = spec.get("theta_l")
        if tl is not None:
            if data != "capture":
                raise _err(origin, where, "theta_l only applies to data = 'capture'")
            if (
                not isinstance(tl, list)
                or not tl
                or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in tl)
            ):
                raise _err(origin, where, f"theta_l must be a list of angles (deg), got {tl!r}")
            tl = tuple(float(v) for v in tl)
        subsets[name] = Subset(name, data, tl, str(spec.get("label", "")))
    return subsets


def _parse_sample(
    d: Any, k: int, base: Path, origin: str, subsets: dict[str, Subset]
) -> SampleSpec:
    where = f"sample {k + 1}"
    if not isinstance(d, Mapping):
        raise _err(origin, where, "expected a [[sample]] table")
    _check_keys(d, _SAMPLE_KEYS, origin, where)
    name = d.get("name")
    if not isinstance(name, str) or not NAME_RE.match(name) or "--" in name:
        raise _err(origin, where, f"name {name!r}: use letters, digits and . _ = + - (no '--')")
    where = f"sample {name!r}"
    template = None
    if "simulate" in d and "rig" in d:  # simulate with this rig as the template
        if not isinstance(d["rig"], str):
            raise _err(origin, where, "rig must be a file path")
        template = _resolve_path(base, d["rig"], origin, where)
    sources = [s for s in SAMPLE_SOURCES if s in d and not (s == "rig" and template)]
    if len(sources) != 1:
        raise _err(origin, where, f"give exactly one of {', '.join(SAMPLE_SOURCES)}")
    source = sources[0]
    value = d[source]
    if not isinstance(value, str) or not value:
        raise _err(origin, where, f"{source} must be a string")
    if source == "nbrdf":
        path = value
        _check_material(f"nbrdf:{value}" if ":" not in value else value, origin, where)
    elif source == "simulate":
        path = value if value.startswith("nbrdf:") else _resolve_path(base, value, origin, where)
        _check_material(path, origin, where)
    else:
        path = _resolve_path(base, value, origin, where)
    gcms = d.get("gcms")
    if gcms is not None:
        if not isinstance(gcms, str):
            raise _err(origin, where, "gcms must be a file path")
        gcms = _resolve_path(base, gcms, origin, where)
    evaluate = d.get("evaluate", "all")
    if evaluate not in subsets:
        raise _err(origin, where, f"evaluate: unknown subset {evaluate!r}")
    options = d.get("options", {})
    if not isinstance(options, Mapping):
        raise _err(origin, where, "options must be a table")
    _check_sample_options(options, origin, f"{where}: options")
    reference = d.get("reference")
    if reference is not None:
        if not isinstance(reference, str):
            raise _err(origin, where, "reference must be a material file or nbrdf:NAME")
        if not reference.startswith("nbrdf:"):
            reference = _resolve_path(base, reference, origin, where)
        _check_material(reference, origin, where)
    spec = SampleSpec(name, source, path, gcms, evaluate, dict(options), reference, template)
    if subsets[evaluate].data not in spec.kinds():
        raise _err(
            origin, where, f"evaluate: subset {evaluate!r} needs {subsets[evaluate].data} data"
        )
    return spec


def _check_material(spec: str, origin: str, where: str) -> None:
    from ..material import load_material

    try:
        load_material(spec)
    except GonioError as exc:
        raise _err(origin, where, str(exc)) from None


def _parse_group(
    g: Any,
    k: int,
    study_seeds: list[int],
    base_fit: Mapping[str, Any],
    samples: dict[str, SampleSpec],
    subsets: dict[str, Subset],
    origin: str,
) -> list[FitSpec]:
    from ..metrics import get_metric
    from ..models import get_model

    where = f"fits {k + 1}"
    if not isinstance(g, Mapping):
        raise _err(origin, where, "expected a [[fits]] table")
    _check_keys(g, _GROUP_KEYS, origin, where)
    names = _str_list(g.get("samples", list(samples)), origin, f"{where}: samples")
    models = _str_list(g.get("models", ["abc"]), origin, f"{where}: models")
    metrics = _str_list(g.get("metrics", ["m2"]), origin, f"{where}: metrics")
    optimizers = _str_list(g.get("optimizers", ["ga"]), origin, f"{where}: optimizers")
    subset_names = _str_list(g.get("subsets", ["all"]), origin, f"{where}: subsets")
    seeds = _seed_list(g.get("seeds", study_seeds), origin, f"{where}: seeds")
    opts = g.get("fit", {})
    if not isinstance(opts, Mapping):
        raise _err(origin, where, "fit must be a table of fit options")
    options = {**base_fit, **opts}
    _check_fit_options(options, origin, where)
    for s in names:
        if s not in samples:
            raise _err(origin, where, f"unknown sample {s!r} (samples: {', '.join(samples)})")
    for m in models:
        try:
            get_model(m)
        except GonioError as exc:
            raise _err(origin, where, str(exc)) from None
    for m in metrics:
        try:
            get_metric(m)
        except GonioError as exc:
            raise _err(origin, where, str(exc)) from None
    known = known_optimizers()
    for o in optimizers:
        if o not in known:
            raise _err(origin, where, f"unknown optimiser {o!r}; known: {', '.join(known)}")
    for s in subset_names:
        if s not in subsets:
            raise _err(origin, where, f"unknown subset {s!r}; known: {', '.join(subsets)}")
    _check_fit_values(options, models, origin, where)
    out = []
    for sample in names:
        for subset in subset_names:
            need = subsets[subset].data
            if need not in samples[sample].kinds():
                raise _err(
                    origin, where, f"sample {sample!r} has no {need} data for subset {subset!r}"
                )
        for model in models:
            for metric in metrics:
                for subset in subset_names:
                    for opt in optimizers:
                        for seed in seeds:
                            out.append(
                                FitSpec(sample, model, metric.lower(), subset, opt, seed, options)
                            )
    return out


def parse_study(d: Mapping[str, Any], base: Path, origin: str, path: Path | None = None) -> Study:
    """Validate a parsed study mapping (paths relative to ``base``)."""
    _check_keys(d, _TOP_KEYS, origin, "")
    name = d.get("name", path.stem if path else "study")
    if not isinstance(name, str) or not name:
        raise _err(origin, "name", "must be a non-empty string")
    seeds = _seed_list(d.get("seeds", [1]), origin, "seeds")
    base_fit = d.get("fit", {})
    if not isinstance(base_fit, Mapping):
        raise _err(origin, "[fit]", "must be a table of fit options")
    subsets = _parse_subsets(d.get("subsets"), origin)
    raw_samples = d.get("sample")
    if not isinstance(raw_samples, list) or not raw_samples:
        raise _err(origin, "", "no samples: add at least one [[sample]] table")
    samples: dict[str, SampleSpec] = {}
    for k, s in enumerate(raw_samples):
        spec = _parse_sample(s, k, base, origin, subsets)
        if spec.name in samples:
            raise _err(origin, f"sample {k + 1}", f"duplicate sample name {spec.name!r}")
        samples[spec.name] = spec
    groups = d.get("fits", [{}])
    if isinstance(groups, Mapping):
        groups = [groups]
    if not isinstance(groups, list) or not groups:
        raise _err(origin, "", "no fits: add at least one [[fits]] table")
    fits: list[FitSpec] = []
    seen: dict[str, int] = {}
    for k, g in enumerate(groups):
        for spec in _parse_group(g, k, seeds, base_fit, samples, subsets, origin):
            if spec.name in seen:
                raise _err(
                    origin,
                    f"fits {k + 1}",
                    f"duplicate job name {spec.name!r} (also made by fits {seen[spec.name]})",
                )
            seen[spec.name] = k + 1
            fits.append(spec)
    report = d.get("report", {})
    if not isinstance(report, Mapping):
        raise _err(origin, "[report]", "must be a table")
    _check_report(report, subsets, origin)
    workers = d.get("workers", 2)
    if not isinstance(workers, int) or isinstance(workers, bool) or workers < 0:
        raise _err(origin, "workers", f"must be an integer >= 0, got {workers!r}")
    scheduler = d.get("scheduler")
    if scheduler is not None and not isinstance(scheduler, str):
        raise _err(origin, "scheduler", "must be an address such as 'tcp://HOST:8786'")
    if not isinstance(d.get("title", ""), str):
        raise _err(origin, "title", f"must be a string, got {d['title']!r}")
    if scheduler is not None:  # its form, before anything is written (reaching it: later)
        from .batch import scheduler_address

        try:
            scheduler_address(scheduler)
        except GonioError as exc:
            raise _err(origin, "scheduler", str(exc)) from None
    return Study(
        name=name,
        path=path,
        samples=samples,
        subsets=subsets,
        fits=fits,
        report=dict(report),
        workers=workers,
        scheduler=scheduler,
        title=str(d.get("title", report.get("title", name))),
    )


def load_study(path: str | os.PathLike[str]) -> Study:
    """Read and validate a study file (TOML); every problem is one :class:`GonioError`."""
    p = Path(path)
    if p.is_dir():
        raise GonioError(f"{p}: is a folder, not a study file (.toml)")
    if not p.is_file():
        raise GonioError(f"{p}: no such study file")
    try:
        d = tomllib.loads(p.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise GonioError(f"{p}: not a valid TOML study file ({exc})") from None
    return parse_study(d, p.resolve().parent, str(p), p)
