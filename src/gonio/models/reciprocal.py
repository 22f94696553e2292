"""The Helmholtz-reciprocal part of a BRDF: ``f_R(wi, wo) = (f(wi, wo) + f(wo, wi)) / 2``.

Every passive BRDF is reciprocal, ``f(wi, wo) = f(wo, wi)`` (Helmholtz reciprocity), and every
analytic model of :mod:`gonio.models` is reciprocal by construction. A neural BRDF is not: the
Sztrajman et al. (2021) network reads the Rusinkiewicz difference vector of ``wi`` only, and
its two orientations of one pair differ (up to ΔE00 14 at the ASTM E2194 geometries for the
RGL satin; :func:`gonio.color.reciprocity_defect`, ``benchmarks/bench_goniochromatic.py``).
The asymmetry is a representation error of the network, not a property of the material::

    f_R(wi, wo) = 1/2 (f(wi, wo) + f(wo, wi))                                       (RC.1)

is the reciprocal projection (``f_R`` is reciprocal, equals ``f`` when ``f`` is, and is the
nearest reciprocal function to ``f`` in L2 over direction pairs: ``f - f_R`` is the
antisymmetric part, orthogonal to every symmetric function).

:class:`Reciprocal` wraps any model; it is written against :class:`~gonio.backend.Ops` (the
swapped geometry is built from the same components), so it evaluates through
:meth:`Model.evaluate` / ``Material.evaluate`` like every model. It is not fittable and the
renderers refuse it (its name is not a registered plugin). Tests:
``tests/models/test_reciprocal.py``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ..backend import Ops
from .base import Geometry, Model

__all__ = ["Reciprocal", "reciprocal_model"]


class Reciprocal(Model):
    """Eq. RC.1 over ``inner``: same parameters, evaluated in both orientations and averaged."""

    fittable = False
    is_neural = False  # the neural plugin would render the raw network: refused by name instead
    inner: Model

    def __init__(self, inner: Model) -> None:
        self.inner = inner

    def __repr__(self) -> str:
        return f"Reciprocal({self.inner!r})"

    def rgb(self, ops: Ops, g: Geometry, q: Mapping[str, Any]) -> tuple[Any, Any, Any]:
        """Eq. RC.1: the inner model at ``(wi, wo)`` and at ``(wo, wi)``, averaged."""
        swapped = Geometry.from_components(ops, g.wo, g.wi)
        a = self.inner.rgb(ops, g, q)
        b = self.inner.rgb(ops, swapped, q)
        return (0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1]), 0.5 * (a[2] + b[2]))

    def sampling_roughness(self, params: Mapping[str, Any]) -> float:
        return self.inner.sampling_roughness(params)


def reciprocal_model(inner: Model) -> Reciprocal:
    """The reciprocal part (Eq. RC.1) of ``inner`` as a model (idempotent on a wrapper)."""
    if isinstance(inner, Reciprocal):
        return inner
    base = type(inner)
    cls = type(
        f"Reciprocal{base.__name__}",
        (Reciprocal,),
        {
            "name": f"reciprocal({inner.name})",
            "title": f"Reciprocal part of {inner.title or inner.name} (Eq. RC.1)",
            "equation": f"f_R = (f(wi, wo) + f(wo, wi)) / 2, f: {inner.equation}",
            "convention": inner.convention,
            "parameters": tuple(inner.parameters),
        },
    )
    return cls(inner)
