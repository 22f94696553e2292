"""Per-channel-lobe variants of separable models: each channel has its own lobe shape.

A shared-lobe model (``fr_c = d_c / pi + s_c L(g; theta)``) only scales one shape per channel,
so its hue cannot change with angle. The per-channel variant gives every channel its own shape
parameters ``theta_c``::

    fr_c = d_c / pi + s_c L(g; theta_c)                                    (PC.1)

with ``L`` the base model's :meth:`~gonio.models.base.Model.lobe` (the formula is not restated:
each channel calls the base lobe with that channel's shape values). The linear scales stay
per channel and are still solved by the variable projection; with per-channel lobes each
channel's 2 x 2 problem uses its own lobe (:meth:`gonio.fit.engine.NumpyCost.lobe_sums`).

Registered variants: ``abc_rgb`` (B, C, eta per channel) and ``ggx_rgb`` (alpha, eta per
channel). With equal shapes in the three channels they reduce to ``abc`` / ``ggx`` exactly
(``tests/models/test_per_channel.py``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

from ..backend import Ops
from .abc_microfacet import ABCMicrofacet
from .base import CHANNELS, Geometry, Model, Parameter
from .ggx import GGX

__all__ = ["ABCPerChannel", "GGXPerChannel", "channel_params", "per_channel_model"]


def channel_params(model: type[Model], q: Mapping[str, Any], c: int) -> dict[str, Any]:
    """Channel ``c``'s parameter set of the base ``model`` from a per-channel set ``q``."""
    out: dict[str, Any] = {}
    for p in model.parameters:
        v = q[p.name]
        out[p.name] = v if p.per_channel else (v[c] if isinstance(v, list | tuple) else v)
    return out


def per_channel_model(base: type[Model], shape: tuple[str, ...], name: str) -> type[Model]:
    """A subclass of ``base`` whose ``shape`` parameters are per channel (Eq. PC.1)."""
    for s in shape:
        if base.parameter(s).per_channel:
            raise ValueError(f"{base.name}.{s} is already per channel")

    def widen(p: Parameter) -> Parameter:
        if p.name not in shape:
            return p
        return dataclasses.replace(p, per_channel=True, description=p.description + ", per channel")

    class PerChannel(base):  # type: ignore[valid-type, misc]
        parameters = tuple(widen(p) for p in base.parameters)
        base_model = base
        per_channel_shape = shape
        search_restarts = 2

        def lobe(self, ops: Ops, g: Geometry, q: Mapping[str, Any]) -> Any:
            """``(L(g; theta_r), L(g; theta_g), L(g; theta_b))`` of Eq. PC.1."""
            return tuple(base.lobe(self, ops, g, channel_params(base, q, c)) for c in range(3))

        def sampling_roughness(self, params: Mapping[str, Any]) -> float:
            alphas = [
                base.sampling_roughness(self, channel_params(base, params, c))
                for c in range(len(CHANNELS))
            ]
            return float(min(alphas))  # the sharpest channel sets the sampling lobe

    PerChannel.name = name
    PerChannel.title = f"{base.title}, per-channel lobes"
    PerChannel.equation = f"Eq. PC.1 over {base.name}: {base.equation}"
    PerChannel.convention = f"{base.convention}; {', '.join(shape)} per channel"
    PerChannel.__name__ = PerChannel.__qualname__ = f"{base.__name__}PerChannel"
    return PerChannel


ABCPerChannel = per_channel_model(ABCMicrofacet, ("B", "C", "eta"), "abc_rgb")
GGXPerChannel = per_channel_model(GGX, ("alpha", "eta"), "ggx_rgb")
