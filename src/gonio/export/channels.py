"""The colours of export files: linear sRGB (D65), as glTF, OpenPBR / MaterialX, USD and
Mitsuba read them.

A material fitted in another channel space (camera RGB, white-normalised CIE XYZ) has its data
converted before a target's BRDF is fitted to them::

    beta_sRGB = M_sRGB^-1 diag(W_D65 / W_src) XYZ_src(beta)                          (EX.1)

``beta = pi fr`` (radiance factor), ``XYZ_src`` the material's colour space
(:func:`gonio.color.colorimetry.color_space`: camera RGB through its characterisation, linear or
root-polynomial; XYZ as it is), ``W_src`` its reference white (``Y = 1``), ``W_D65`` sRGB's and
``M_sRGB`` linear sRGB -> XYZ. The middle step is the von Kries transform in XYZ ("XYZ
scaling"): it maps the source white onto D65 and leaves every colour's CIELAB unchanged
(``L*, a*, b*`` depend on ``XYZ / W`` only), so an export's ΔE00 against the source
(:mod:`gonio.export.targets`) measures the target's BRDF, not the conversion
(``tests/export/test_export_channels.py``). ``model_rgb`` is linear sRGB by convention and is
not converted. The equation is :func:`gonio.color.colorimetry.to_srgb`; the Mitsuba plugin
applies its 3×3 (:func:`gonio.render.plugins.render_conversion`) to the fr of renders.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..color.colorimetry import SRGB_CHANNELS, color_space, to_srgb
from ..material import Material
from ..samples import SampleTable

__all__ = ["EXPORT_CHANNELS", "converted_note", "srgb_table", "with_characterisation"]

EXPORT_CHANNELS = "srgb_linear"  #: the channel space written into every export file


def srgb_table(material: Material, table: SampleTable) -> SampleTable:
    """``table`` (in ``material``'s channels) in linear sRGB by Eq. EX.1; itself when its
    channels are linear sRGB already. Raises the colour space's error (e.g. camera RGB with no
    characterisation) when the channels cannot be turned into colour."""
    if material.channels in SRGB_CHANNELS:
        return table
    rgb = to_srgb(color_space(material.channels, material.provenance), np.pi * table.rgb) / np.pi
    return table.with_rgb(rgb, channels=EXPORT_CHANNELS, converted_from=material.channels)


def converted_note(material: Material) -> str | None:
    """One sentence for a result whose file holds converted colours (None: no conversion)."""
    if material.channels in SRGB_CHANNELS:
        return None
    return (
        f"colours converted from {material.channels} to linear sRGB (D65) by Eq. EX.1, CIELAB kept"
    )


def with_characterisation(material: Material, characterisation: Any) -> Material:
    """``material`` with ``characterisation`` (camera RGB -> XYZ) in its provenance, where
    :func:`gonio.color.colorimetry.color_space` reads it."""
    prov = {**(material.provenance or {}), "characterisation": characterisation.to_dict()}
    return Material(
        material.model,
        material.params,
        name=material.name,
        channels=material.channels,
        provenance=prov,
    )
