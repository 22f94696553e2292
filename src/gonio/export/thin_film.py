"""Thin-film (iridescence) parameters -> glTF ``KHR_materials_iridescence`` and OpenPBR.

A thin-film model (the goniochromatic work) describes a dielectric film of thickness ``d`` and
index ``n_film`` over the base. Both targets take the same three physical quantities, in
different units:

=====================  ====================================  ================================
quantity               glTF ``KHR_materials_iridescence``    OpenPBR 1.1 (MaterialX 1.39)
=====================  ====================================  ================================
film weight            ``iridescenceFactor`` (0..1)          ``thin_film_weight`` (0..1)
film index             ``iridescenceIor`` (default 1.3)      ``thin_film_ior`` (default 1.4)
thickness              ``iridescenceThicknessMaximum`` (nm)  ``thin_film_thickness`` (**um**)
=====================  ====================================  ================================

Without a thickness texture glTF uses ``iridescenceThicknessMaximum`` as the thickness;
``iridescenceThicknessMinimum`` is then unused and is written equal to it. OpenPBR's
``open_pbr_surface`` multiplies ``thin_film_thickness`` by 1000 to get nanometres (see its
MaterialX node graph, ``thin_film_thickness_nm``).

The mapping is pluggable: :func:`register_thin_film` tells the exporter which parameters of a
model are the film's (``THIN_FILM_MODELS[model_name] = ThinFilmKeys(...)``), so a thin-film model
that lands later needs one registration line, not an exporter change.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from ..errors import GonioError

__all__ = [
    "OPENPBR_FILM_DEFAULTS",
    "THIN_FILM_MODELS",
    "ThinFilm",
    "ThinFilmKeys",
    "from_gltf",
    "from_openpbr",
    "register_thin_film",
    "thin_film_of",
    "to_gltf",
    "to_openpbr",
]


@dataclass(frozen=True)
class ThinFilm:
    """A film: ``weight`` (0..1), ``ior``, ``thickness_nm`` (nanometres; the mean of a spread
    film), ``spread`` (relative half-width of a uniform thickness spread, which no target's
    film holds: glTF only with a thickness texture, which gonio does not write)."""

    weight: float
    ior: float
    thickness_nm: float
    spread: float = 0.0

    def __post_init__(self) -> None:
        if not 0.0 <= self.weight <= 1.0:
            raise GonioError(f"thin film weight {self.weight}: must be in [0, 1]")
        if not self.ior >= 1.0:
            raise GonioError(f"thin film ior {self.ior}: must be >= 1")
        if not self.thickness_nm >= 0.0:
            raise GonioError(f"thin film thickness {self.thickness_nm} nm: must be >= 0")
        if not 0.0 <= self.spread < 1.0:
            raise GonioError(f"thin film thickness spread {self.spread}: must be in [0, 1)")

    def spread_note(self) -> str:
        """What a target's film leaves out of this one ('' for an unspread film)."""
        if self.spread == 0.0:
            return ""
        pct = f"{100 * self.spread:.3g}"
        return f"; the film's thickness spread ±{pct} % is not held (written: its mean thickness)"


@dataclass(frozen=True)
class ThinFilmKeys:
    """Which parameters of a model are the film's; ``thickness_scale`` converts to nm."""

    thickness: str
    ior: str
    weight: str | None = None  # None: weight 1
    thickness_scale: float = 1.0
    spread: str | None = None  # None: one thickness


THIN_FILM_MODELS: dict[str, ThinFilmKeys] = {}


def register_thin_film(model_name: str, keys: ThinFilmKeys) -> None:
    """Declare the film parameters of a model (for the glTF and OpenPBR exports)."""
    THIN_FILM_MODELS[model_name] = keys


def thin_film_of(model_name: str, params: Mapping[str, Any]) -> ThinFilm | None:
    """The film of a parameter set of a registered model, else None."""
    keys = THIN_FILM_MODELS.get(model_name)
    if keys is None:
        return None
    try:
        weight = 1.0 if keys.weight is None else float(params[keys.weight])
        spread = 0.0 if keys.spread is None else float(params[keys.spread])
        d = float(params[keys.thickness]) * keys.thickness_scale
        return ThinFilm(weight, float(params[keys.ior]), d, spread)
    except KeyError as exc:
        raise GonioError(f"model {model_name!r}: thin-film parameter {exc} is missing") from None


def to_gltf(film: ThinFilm) -> dict[str, float]:
    """``KHR_materials_iridescence`` of a film (no textures: thickness = maximum)."""
    return {
        "iridescenceFactor": film.weight,
        "iridescenceIor": film.ior,
        "iridescenceThicknessMinimum": film.thickness_nm,
        "iridescenceThicknessMaximum": film.thickness_nm,
    }


def from_gltf(ext: Mapping[str, Any]) -> ThinFilm:
    """A film from ``KHR_materials_iridescence`` (glTF defaults for missing keys)."""
    return ThinFilm(
        float(ext.get("iridescenceFactor", 0.0)),
        float(ext.get("iridescenceIor", 1.3)),
        float(ext.get("iridescenceThicknessMaximum", 400.0)),
    )


def to_openpbr(film: ThinFilm) -> dict[str, float]:
    """OpenPBR ``thin_film_*`` inputs (thickness in micrometres)."""
    return {
        "thin_film_weight": film.weight,
        "thin_film_ior": film.ior,
        "thin_film_thickness": film.thickness_nm / 1000.0,
    }


#: OpenPBR 1.1's thin-film inputs and their defaults (thickness in micrometres)
OPENPBR_FILM_DEFAULTS = {"thin_film_weight": 0.0, "thin_film_thickness": 0.5, "thin_film_ior": 1.4}


def from_openpbr(inputs: Mapping[str, Any]) -> ThinFilm:
    """A film from OpenPBR inputs (:data:`OPENPBR_FILM_DEFAULTS` for missing keys)."""
    d = {k: float(inputs.get(k, v)) for k, v in OPENPBR_FILM_DEFAULTS.items()}
    return ThinFilm(d["thin_film_weight"], d["thin_film_ior"], d["thin_film_thickness"] * 1000.0)


#: gonio's thin-film model (Eq. TF.1): its film goes to the glTF file one to one
register_thin_film("thin_film", ThinFilmKeys(thickness="d", ior="eta_film"))
#: with a thickness spread: the film at its mean thickness (glTF/OpenPBR hold no spread)
register_thin_film("thin_film_spread", ThinFilmKeys(thickness="d", ior="eta_film", spread="spread"))
