"""Mitsuba 3 BSDF plugins for every gonio model, evaluating the model's own formula.

Each plugin calls :meth:`gonio.models.base.Model.fr` with :func:`gonio.backend.drjit_ops` on
Mitsuba's Dr.Jit arrays: the formula the fitter uses, not a second copy of it.

Direction mapping (docs/ARCHITECTURE.md): Mitsuba's ``si.wi`` (toward the camera) is gonio's
``wo``; the ``wo`` argument of ``eval`` (toward the light) is gonio's ``wi``. ``eval`` returns
``fr cos(theta_light)``, zero below the horizon (the BSDFs are one-sided, front side only).

Importance sampling is a two-lobe mixture: a cosine-weighted hemisphere (diffuse) and GGX
visible-normal sampling with ``alpha = model.sampling_roughness(params)`` (specular), picked
with probability ``1 - p_spec`` / ``p_spec``; ``p_spec`` comes from a rough estimate of the
specular share of the directional albedo (:func:`specular_share`). ``pdf`` is the mixture
density, ``sample`` returns ``eval / pdf``. The BSDF context's component masks are not used
(both lobes are always evaluated), which is what Mitsuba's path tracers need.

Parameter values reach the kernels as opaque Dr.Jit scalars, so materials of one model share
one compiled kernel.

Plugins are named ``gonio_<model>`` (``gonio_abc``, ``gonio_lafortune``, ``gonio_ward``, ...)
and ``gonio_nbrdf`` for neural BRDFs. :func:`mitsuba_bsdf_dict` gives the ``mi.load_dict``
dictionary of a :class:`~gonio.material.Material`.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from ..backend import NUMPY, drjit_ops
from ..errors import GonioError
from ..models import MODELS, Geometry, Model
from ..models.color_table import CELLS
from ..models.terms import ggx_distribution
from .variant import use_mitsuba

if TYPE_CHECKING:
    from ..material import Material

__all__ = [
    "NEURAL_PLUGIN",
    "ensure_plugins",
    "mitsuba_bsdf_dict",
    "plugin_name",
    "specular_share",
]

PREFIX = "gonio_"
NEURAL_PLUGIN = "gonio_nbrdf"
#: the plugin properties of the 3×3 (row-major) that takes a material's fr to linear sRGB
SRGB_KEYS = tuple(f"to_srgb_{i}{j}" for i in range(3) for j in range(3))
_REGISTERED: set[tuple[str, str]] = set()
_DIFFUSE_PARAMS = ("kd", "rho_d")


def plugin_name(model: Model) -> str:
    """Mitsuba plugin name of a model: ``gonio_<name>``, or ``gonio_nbrdf`` for neural BRDFs."""
    if _is_neural(model):
        return NEURAL_PLUGIN
    return PREFIX + model.name


def _is_neural(model: Model) -> bool:
    return bool(getattr(model, "is_neural", False))


# ------------------------------------------------------------------ sampling-lobe estimate
def _ggx_sample_wi(wo: np.ndarray, alpha: float, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Directions ``wi`` reflected about GGX-distributed normals (pdf D(m) cos(m))."""
    tan2 = alpha * alpha * u / np.maximum(1.0 - u, 1e-12)
    cos_m = 1.0 / np.sqrt(1.0 + tan2)
    sin_m = np.sqrt(np.maximum(1.0 - cos_m * cos_m, 0.0))
    phi = 2.0 * np.pi * v
    m = np.stack([sin_m * np.cos(phi), sin_m * np.sin(phi), cos_m], axis=-1)
    return 2.0 * np.sum(wo * m, axis=-1, keepdims=True) * m - wo


def _mixture_pdf(wi: np.ndarray, wo: np.ndarray, alpha: float) -> np.ndarray:
    """50/50 density of cosine and GGX-normal sampling (only to estimate an integral)."""
    m = wi + wo
    m /= np.maximum(np.linalg.norm(m, axis=-1, keepdims=True), 1e-12)
    cos_m = np.clip(m[:, 2], 0.0, 1.0)
    p_spec = ggx_distribution(NUMPY, cos_m, 1.0 - cos_m * cos_m, alpha) * cos_m
    p_spec /= np.maximum(4.0 * np.abs(np.sum(wo * m, axis=-1)), 1e-12)
    return 0.5 * np.maximum(wi[:, 2], 0.0) / np.pi + 0.5 * p_spec


def specular_share(model: Model, params: Mapping[str, Any], alpha: float, n: int = 64) -> float:
    """Rough specular fraction of the directional albedo, averaged over three view angles.

    The total albedo ``int fr cos dwi`` is a deterministic mixture-importance estimate
    (``2 n^2`` stratified samples); the diffuse albedo is the model's ``kd``/``rho_d`` when it
    has one, else ``pi min(fr)`` over the samples. Only the variance of renders depends on it.
    """
    grid = (np.arange(n) + 0.5) / n
    u, v = (a.ravel() for a in np.meshgrid(grid, grid, indexing="ij"))
    diffuse_param = next((params[p] for p in _DIFFUSE_PARAMS if p in params), None)
    shares = []
    for theta in np.radians([0.0, 40.0, 70.0]):
        wo1 = np.array([np.sin(theta), 0.0, np.cos(theta)])
        cos_dirs = np.stack(
            [
                np.sqrt(u) * np.cos(2 * np.pi * v),
                np.sqrt(u) * np.sin(2 * np.pi * v),
                np.sqrt(np.maximum(1.0 - u, 0.0)),
            ],
            axis=-1,
        )
        wi = np.concatenate([cos_dirs, _ggx_sample_wi(wo1[None], alpha, u, v)])
        wo = np.broadcast_to(wo1, wi.shape)
        fr = model.fr(NUMPY, Geometry.from_vectors(wi, wo), params)
        fr_mean = np.mean(np.stack(np.broadcast_arrays(*fr), axis=-1), axis=-1)
        ok = wi[:, 2] > 0
        pdf = _mixture_pdf(wi, wo, alpha)
        integrand = np.where(ok, fr_mean * np.maximum(wi[:, 2], 0.0), 0.0)
        total = float(np.mean(np.where(pdf > 0, integrand / np.maximum(pdf, 1e-30), 0.0)))
        if diffuse_param is not None:
            diffuse = float(np.mean(diffuse_param))
        else:
            diffuse = float(np.pi * np.min(np.where(ok, fr_mean, np.inf)))
        diffuse = min(max(diffuse, 0.0), total)
        shares.append((total - diffuse) / total if total > 0 else 0.5)
    return float(np.clip(np.mean(shares), 0.2, 0.95))


# ------------------------------------------------------------------ the plugin
def _flat_props(model: Model, props: Any) -> dict[str, Any]:
    """Flat parameter values from Mitsuba properties -> validated parameter set."""
    names = model.flat_names()
    missing = [n for n in names if n not in props]
    if missing:
        raise GonioError(
            f"Mitsuba plugin {plugin_name(model)}: missing parameter(s) {', '.join(missing)}"
        )
    return model.unpack([float(props[n]) for n in names])


def _opaque(mi: Any, value: Any) -> Any:
    """Floats (nested in dicts/lists) -> opaque Dr.Jit scalars on JIT variants, else as is."""
    if isinstance(value, dict):
        return {k: _opaque(mi, v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return tuple(_opaque(mi, v) for v in value)
    if mi.Float is float:  # scalar variants
        return float(value)
    import drjit as dr

    return dr.opaque(mi.Float, float(value))


def _make_class(mi: Any, model: Model | None) -> type:
    """A ``mi.BSDF`` subclass evaluating ``model`` (``None``: a neural BRDF named in props)."""
    import drjit as dr

    ops = drjit_ops()
    diffuse_flags = mi.BSDFFlags.DiffuseReflection | mi.BSDFFlags.FrontSide
    glossy_flags = mi.BSDFFlags.GlossyReflection | mi.BSDFFlags.FrontSide

    class GonioBSDF(mi.BSDF):
        def __init__(self, props: Any) -> None:
            mi.BSDF.__init__(self, props)
            if model is None:
                from ..models.neural import load_neural_brdf

                if "source" not in props:
                    raise GonioError(f"Mitsuba plugin {NEURAL_PLUGIN}: no 'source' given")
                self.model = load_neural_brdf(str(props["source"]))
                self.params: dict[str, Any] = {}
            else:
                self.model = model
                self.params = _flat_props(model, props)
            alpha = (
                float(props["sampling_alpha"])
                if "sampling_alpha" in props
                else self.model.sampling_roughness(self.params)
            )
            self.alpha = float(min(max(alpha, 0.01), 1.0))
            self.p_spec = (
                float(props["specular_prob"])
                if "specular_prob" in props
                else specular_share(self.model, self.params, self.alpha)
            )
            # opaque JIT inputs: one compiled kernel serves every parameter value of a model
            scalars, cells = self.model.split_cells(self.params)
            self.q = _opaque(mi, scalars)
            if cells is not None:  # a table model: its cells in one opaque array
                self.q[CELLS] = ops.cells(cells, Float=mi.Float)
            self.p_spec_jit = _opaque(mi, self.p_spec)
            keys = [k for k in SRGB_KEYS if k in props]
            if keys and len(keys) != len(SRGB_KEYS):
                raise GonioError(f"Mitsuba plugin: to_srgb needs all of {', '.join(SRGB_KEYS)}")
            self.to_srgb = [_opaque(mi, float(props[k])) for k in keys] or None
            alpha_jit = _opaque(mi, self.alpha)
            self.distr = mi.MicrofacetDistribution(mi.MicrofacetType.GGX, alpha_jit, True)
            self.m_components = [diffuse_flags, glossy_flags]
            self.m_flags = diffuse_flags | glossy_flags

        # gonio geometry: light = Mitsuba's wo, camera = Mitsuba's si.wi
        def _value(self, si: Any, wo: Any) -> Any:
            g = Geometry.from_components(ops, (wo.x, wo.y, wo.z), (si.wi.x, si.wi.y, si.wi.z))
            r, gg, b = self.model.fr(ops, g, self.q)
            if self.to_srgb is not None:  # Eq. EX.1: the material's channels -> linear sRGB
                c = self.to_srgb
                r, gg, b = (c[3 * i] * r + c[3 * i + 1] * gg + c[3 * i + 2] * b for i in range(3))
            return mi.Color3f(r, gg, b) * dr.maximum(wo.z, 0.0)

        def _pdf(self, si: Any, wo: Any) -> Any:
            m = dr.normalize(wo + si.wi)
            p_diff = mi.warp.square_to_cosine_hemisphere_pdf(wo)
            p_glossy = self.distr.pdf(si.wi, m) / dr.maximum(4.0 * dr.abs(dr.dot(wo, m)), 1e-12)
            return (1.0 - self.p_spec_jit) * p_diff + self.p_spec_jit * p_glossy

        def _valid(self, si: Any, wo: Any, active: Any) -> Any:
            return active & (si.wi.z > 0.0) & (wo.z > 0.0)

        def eval(self, ctx: Any, si: Any, wo: Any, active: Any = True) -> Any:
            return dr.select(self._valid(si, wo, active), self._value(si, wo), 0.0)

        def pdf(self, ctx: Any, si: Any, wo: Any, active: Any = True) -> Any:
            return dr.select(self._valid(si, wo, active), self._pdf(si, wo), 0.0)

        def eval_pdf(self, ctx: Any, si: Any, wo: Any, active: Any = True) -> Any:
            ok = self._valid(si, wo, active)
            return dr.select(ok, self._value(si, wo), 0.0), dr.select(ok, self._pdf(si, wo), 0.0)

        def sample(self, ctx: Any, si: Any, sample1: Any, sample2: Any, active: Any = True) -> Any:
            glossy = sample1 < self.p_spec_jit
            m, _ = self.distr.sample(si.wi, sample2)
            wo = dr.select(
                glossy, mi.reflect(si.wi, m), mi.warp.square_to_cosine_hemisphere(sample2)
            )
            value, pdf = self.eval_pdf(ctx, si, wo, active)
            ok = self._valid(si, wo, active) & (pdf > 0.0)
            bs = dr.zeros(mi.BSDFSample3f)
            bs.wo = wo
            bs.pdf = dr.select(ok, pdf, 0.0)
            bs.eta = 1.0
            bs.sampled_type = dr.select(
                glossy,
                mi.UInt32(+mi.BSDFFlags.GlossyReflection),
                mi.UInt32(+mi.BSDFFlags.DiffuseReflection),
            )
            bs.sampled_component = dr.select(glossy, mi.UInt32(1), mi.UInt32(0))
            return bs, dr.select(ok, value / dr.maximum(pdf, 1e-30), 0.0)

        def traverse(self, callback: Any) -> None:
            pass

        def parameters_changed(self, keys: Any) -> None:
            pass

        def to_string(self) -> str:
            return (
                f"GonioBSDF[model={self.model.name}, params={self.params}, "
                f"sampling_alpha={self.alpha:.4g}, specular_prob={self.p_spec:.3f}]"
            )

    GonioBSDF.__name__ = f"GonioBSDF_{model.name if model else 'nbrdf'}"
    return GonioBSDF


def ensure_plugins(models: list[Model] | None = None) -> Any:
    """Set gonio's Mitsuba variant and register the plugins (idempotent); return ``mitsuba``.

    ``models`` defaults to every model of the registry; the neural plugin is always added.
    """
    mi = use_mitsuba()
    variant = mi.variant()
    for m in [*(models if models is not None else MODELS.values()), None]:
        if m is not None and _is_neural(m):
            m = None
        name = NEURAL_PLUGIN if m is None else PREFIX + m.name
        if (variant, name) in _REGISTERED:
            continue
        cls = _make_class(mi, m)
        mi.register_bsdf(name, lambda props, _cls=cls: _cls(props))
        _REGISTERED.add((variant, name))
    return mi


def mitsuba_bsdf_dict(material: Material, **extra: Any) -> dict[str, Any]:
    """The ``mi.load_dict`` dictionary of a material's gonio BSDF plugin (registers it).

    Analytic models: ``{"type": "gonio_abc", "kd_r": ..., "B": ..., ...}`` (flat parameter
    names, :meth:`Model.flat_names`). Neural BRDFs: ``{"type": "gonio_nbrdf", "source": ...}``.
    ``extra`` may set ``sampling_alpha`` or ``specular_prob`` to override the sampling lobe.
    """
    model = material.model
    if _is_neural(model):
        if not material.source:
            raise GonioError(f"material {material.name!r}: neural BRDF without a source")
        d: dict[str, Any] = {"type": NEURAL_PLUGIN, "source": str(material.source)}
    else:
        if MODELS.get(model.name) is not model and type(MODELS.get(model.name)) is not type(model):
            raise GonioError(
                f"material {material.name!r}: the renderer does not know model {model.name!r} "
                f"(known: {', '.join(sorted(MODELS))}, nbrdf)"
            )
        d = {"type": PREFIX + model.name}
        values = (float(v) for v in model.pack(material.params))
        d.update(zip(model.flat_names(), values, strict=True))
    unknown = sorted(set(extra) - {"sampling_alpha", "specular_prob"})
    if unknown:
        raise GonioError(f"mitsuba_bsdf_dict: unknown option(s) {', '.join(unknown)}")
    d.update({k: float(v) for k, v in extra.items()})
    if (c := render_conversion(material)) is not None:
        d.update(zip(SRGB_KEYS, (float(v) for v in c.ravel()), strict=True))
    ensure_plugins([model])
    return d


def render_conversion(material: Material) -> np.ndarray | None:
    """The 3×3 of Eq. EX.1 (:func:`gonio.color.colorimetry.srgb_matrix`) that the plugin
    applies to a material's fr, so that renders are linear sRGB like every Mitsuba scene;
    ``None`` for linear-sRGB channels, and for channels with no colour space (camera RGB with
    no characterisation: rendered as they are, and the CLI warns)."""
    from ..color.colorimetry import SRGB_CHANNELS, color_space, srgb_matrix

    if material.channels in SRGB_CHANNELS:
        return None
    try:
        space = color_space(material.channels, material.provenance)
    except GonioError:
        return None
    return srgb_matrix(space)
