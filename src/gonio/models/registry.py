"""Model registry: name -> model instance."""

from __future__ import annotations

from ..errors import ModelError
from .abc_microfacet import ABCMicrofacet
from .base import Model
from .color_table import (
    ABCColorTable,
    ABCColorTable2D,
    ABCColorTable2DCoat,
    ABCColorTable2DFine,
    GGXColorTable,
    GGXColorTable2D,
    GGXColorTable2DCoat,
    GGXColorTable2DFine,
)
from .cook_torrance import CookTorrance, CookTorranceConstantFresnel
from .ggx import GGX
from .lafortune import Lafortune
from .per_channel import ABCPerChannel, GGXPerChannel
from .thin_film import ThinFilmGGX
from .thin_film_spread import ThinFilmSpreadGGX
from .ward import Ward

__all__ = ["MODELS", "get_model", "register_model"]

MODELS: dict[str, Model] = {}


def register_model(model: Model) -> Model:
    """Add a model instance under its :attr:`~Model.name` (e.g. a fixed neural BRDF)."""
    MODELS[model.name] = model
    return model


def get_model(name: str) -> Model:
    """The model called ``name``; :class:`ModelError` listing the known names otherwise."""
    try:
        return MODELS[name]
    except KeyError:
        raise ModelError(
            f"unknown model {name!r}; known models: {', '.join(sorted(MODELS))}"
        ) from None


for _cls in (
    ABCMicrofacet,
    Lafortune,
    CookTorrance,
    CookTorranceConstantFresnel,
    Ward,
    GGX,
    ABCPerChannel,
    GGXPerChannel,
    ThinFilmGGX,
    ThinFilmSpreadGGX,
    ABCColorTable,
    GGXColorTable,
    ABCColorTable2D,
    GGXColorTable2D,
    ABCColorTable2DFine,
    GGXColorTable2DFine,
    ABCColorTable2DCoat,
    GGXColorTable2DCoat,
):
    register_model(_cls())
