"""The parsed rig: its camera, captures and cylinder, in the world frame of the rig file.

What :func:`gonio.measure.rig.load_rig` returns (a :class:`Rig` of :class:`Capture` s, its
pinhole :class:`Camera` per image size) and :mod:`.rig_toml` writes back; the measurement
(:mod:`.extract`, :mod:`.cylinder`, :mod:`.calibrate`) and the simulator read these types.
Floor 4 (measure/), below the rig file's reader; importable from :mod:`gonio.measure.rig`.

World frame (the contract, see ``docs/rig.md``)
-----------------------------------------------
* ``y`` up; the cylinder axis is the world ``y`` axis through the origin.
* The camera is a pinhole at ``(offset_x, offset_y, distance_mm)`` (offset 0 unless given),
  looking toward ``-z``; image x to the right = world ``+x``; image row 0 at the top; the
  principal point is the image centre unless given (pixel ``(j, k)`` spans ``[j, j+1)``, so
  the centre of an image ``W`` wide is at ``x = W / 2``).
* The light is a point source at ``light_distance_mm`` from the origin in the direction
  ``(sin tL cos pL, sin pL, cos tL cos pL)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import GonioError

__all__ = ["Camera", "Capture", "Rig", "RigError"]


DEFAULT_CLIP_MARGIN = 0.02
DEFAULT_AXIS_TOLERANCE = 0.03  # of the apparent radius
DEFAULT_RADIUS_TOLERANCE = 0.03  # relative


class RigError(GonioError):
    """The rig file is malformed or inconsistent (names the file and the field)."""


@dataclass(frozen=True)
class Camera:
    """Pinhole camera of one image size: focal length and principal point in pixels."""

    width: int
    height: int
    f_px: float
    cx: float
    cy: float
    position: tuple[float, float, float]  # world mm

    def ray_slopes(self) -> tuple[np.ndarray, np.ndarray]:
        """Per column ``a_j = (j + 0.5 - cx) / f`` and per row ``b_k = -(k + 0.5 - cy) / f``.

        The ray of pixel ``(k, j)`` is ``(a_j, b_k, -1)`` (unnormalised, world frame).
        """
        a = (np.arange(self.width) + 0.5 - self.cx) / self.f_px
        b = -(np.arange(self.height) + 0.5 - self.cy) / self.f_px
        return a, b


@dataclass(frozen=True)
class Capture:
    """One illumination direction: the photographs and where sample and white are."""

    index: int
    theta_l_deg: float
    phi_l_deg: float
    light_distance_mm: float
    sample: Path
    white: Path
    dark: Path | None = None
    white_dark: Path | None = None
    sample_rows: tuple[int, int] | None = None
    white_rows: tuple[int, int] | None = None
    exposure_ratio: float | str | None = None  # sample / white exposure, "exif"; None: 1
    sample_frames: tuple[Path, ...] = ()  # HDR bracket (sample = the first frame)
    white_frames: tuple[Path, ...] = ()
    sample_exposures: tuple[float, ...] | None = None  # relative exposures; None: from EXIF
    white_exposures: tuple[float, ...] | None = None
    lamp_diameter_mm: float = 0.0  # 0: a point lamp
    lamp_shape: str = "sphere"  # "sphere" or "disc" (facing the cylinder axis)

    def frames(self, which: str) -> tuple[Path, ...]:
        """The photographs of ``"sample"`` or ``"white"``: the bracket, or the one photo."""
        frames = getattr(self, f"{which}_frames")
        return frames or (getattr(self, which),)

    @property
    def same_photo(self) -> bool:
        """Sample and white are strips of one photograph."""
        return self.sample == self.white

    def light_position(self) -> np.ndarray:
        """World position of the lamp (mm)."""
        t, p = math.radians(self.theta_l_deg), math.radians(self.phi_l_deg)
        d = np.array([math.sin(t) * math.cos(p), math.sin(p), math.cos(t) * math.cos(p)])
        return self.light_distance_mm * d

    def label(self) -> str:
        return f"capture {self.index + 1} (theta_l {self.theta_l_deg:g})"


@dataclass(frozen=True)
class Rig:
    """A parsed, validated rig file. Paths are absolute (resolved against the rig file)."""

    radius_mm: float
    distance_mm: float
    white_reflectance: tuple[float, float, float]
    captures: tuple[Capture, ...]
    fov_deg: float | None = None
    focal_length_mm: float | None = None
    pixel_pitch_um: float | None = None
    principal_point_px: tuple[float, float] | None = None
    camera_offset_mm: tuple[float, float] = (0.0, 0.0)
    saturation: float | None = None
    clip_margin: float = DEFAULT_CLIP_MARGIN
    axis_tolerance: float = DEFAULT_AXIS_TOLERANCE
    radius_tolerance: float = DEFAULT_RADIUS_TOLERANCE
    min_cos: float = 0.05
    channels: str = "camera_rgb"
    path: Path | None = None
    extra: dict[str, Any] = field(default_factory=dict)
    #: ``[camera] characterisation``: nikon-d200 | sensitivity file | chart.toml | matrix.json
    #: (relative paths against the rig file; see :mod:`gonio.measure.chart`)
    characterisation: str | None = None
    roll_deg: float = 0.0  # camera rotation about its optical axis (see gonio.measure.lens)
    distortion: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)  # k1 k2 p1 p2 (OpenCV)
    vignetting: tuple[float, ...] = ()  # V = 1 + v1 rho^2 + v2 rho^4 ..., rho: r / half-diagonal
    flat_field: Path | None = None
    read_noise: float = 3.0  # counts (HDR merge weights)
    electrons_per_count: float = 1.0
    #: ``[cylinder] profile = "ellipse"``: semi-axes ``(a, b)`` mm along world x and z
    #: (``radius_mm`` is then ``a``, the half-width the camera sees); None = circle
    semi_axes_mm: tuple[float, float] | None = None

    @property
    def profile(self) -> str:
        """``"circle"`` or ``"ellipse"``."""
        return "circle" if self.semi_axes_mm is None else "ellipse"

    def lens(self) -> Any:
        """The rig's :class:`gonio.measure.lens.Lens` (roll, distortion, vignetting)."""
        from .lens import Lens

        return Lens(self.distortion, self.roll_deg, self.vignetting)

    def camera(self, width: int, height: int) -> Camera:
        """The pinhole camera for an image of ``width`` x ``height`` pixels."""
        if self.fov_deg is not None:
            f_px = (width / 2.0) / math.tan(math.radians(self.fov_deg) / 2.0)
        else:
            assert self.focal_length_mm is not None and self.pixel_pitch_um is not None
            f_px = self.focal_length_mm * 1000.0 / self.pixel_pitch_um
        cx, cy = self.principal_point_px or (width / 2.0, height / 2.0)
        ox, oy = self.camera_offset_mm
        return Camera(width, height, f_px, cx, cy, (ox, oy, self.distance_mm))

    @classmethod
    def paper(cls, captures: tuple[Capture, ...] = (), **changes: Any) -> Rig:
        """The seed paper's rig: 56 mm cylinder, camera 1 m away (fov 8.5 deg), Munsell N9 white
        (rho = 0.7866); ``changes`` replace any field."""
        fields: dict[str, Any] = dict(
            radius_mm=56.0,
            distance_mm=1000.0,
            white_reflectance=(0.7866,) * 3,
            captures=captures,
            fov_deg=8.5,
        )
        fields.update(changes)
        return cls(**fields)

    def with_changes(self, **kwargs: Any) -> Rig:
        """A copy with some fields replaced (e.g. a deliberately wrong radius in tests)."""
        return replace(self, **kwargs)

    def origin(self) -> str:
        return str(self.path) if self.path else "rig"
