"""Exports to other renderers, each fitted to the target's own BRDF (floor 4, beside report/).

* :mod:`.brdfs` -- the targets' BRDFs as gonio models (glTF 2.0 appendix B + KHR_materials_ior
  + KHR_materials_specular; Mitsuba 3 ``blendbsdf(diffuse, roughconductor)``).
* :mod:`.gltf`, :mod:`.mitsuba_native` -- writers and readers with the targets' libraries.
* :mod:`.thin_film` -- the thin-film mapping to ``KHR_materials_iridescence`` / OpenPBR.
* :mod:`.targets` -- fit -> write -> read back -> score (``gonio export --to``).
"""

from .brdfs import TARGET_MODELS
from .targets import (
    TARGETS,
    TargetResult,
    export_all,
    export_to,
    source_table,
    unsupported_targets,
)

__all__ = [
    "TARGETS",
    "TARGET_MODELS",
    "TargetResult",
    "export_all",
    "export_to",
    "source_table",
    "unsupported_targets",
]
