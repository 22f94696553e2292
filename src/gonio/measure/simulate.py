"""Physically based photographs of the cylinder rig, rendered with Mitsuba 3.

:func:`simulate` renders, for each capture of a rig, what the camera of the rig would record:
the cylinder (Mitsuba's analytic ``cylinder`` shape, one per band) carrying the sample and
the reference white (a ``diffuse`` BSDF of the rig's white reflectance), a ``point`` lamp at
the capture's position and a ``perspective`` camera with the rig's field of view, placed
exactly as the rig contract says (``look_at`` from ``(ox, oy, distance)`` toward ``-z``,
``y`` up; Mitsuba then puts world ``+x`` at the image's right and ``+y`` at its top, checked
by a test). Radiance is turned into 16-bit counts with a gain (``exposure``), optional shot
and read noise, an optional dark offset (then a dark frame is written too) and clipping at
65535. The result is a folder of TIFFs plus a rig TOML that :func:`gonio.measure.rig.load_rig`
reads.

Layouts: ``"strips"`` (default, one photograph per capture: the sample band above the
horizontal plane, the white band below, ``sample_rows``/``white_rows`` in the rig) and
``"separate"`` (a sample photograph and a white photograph of the whole cylinder, each with
its own exposure, the ratio written as ``exposure_ratio``).
"""

from __future__ import annotations

import json
import math
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..atomic import atomic_write, check_outputs
from ..errors import GonioError, check_integer
from ..limits import check_memory
from .bsdf_spec import _mitsuba, bsdf_fr, load_bsdf_spec
from .images import write_dng16, write_tiff16
from .rig_toml import rig_to_toml
from .rig_types import Capture, Rig

#: what the simulated photographs hold: Mitsuba's linear sRGB (the rig file written says so)
RENDERED_CHANNELS = "srgb_linear"

__all__ = [
    "Band",
    "SimulateOptions",
    "band_rows",
    "bsdf_fr",
    "load_bsdf_spec",
    "make_bands",
    "planned_files",
    "render_bands",
    "render_capture_set",
    "rig_inputs",
    "simulate",
    "write_capture_set",
]

FULL_SCALE = 65535.0
BYTES_PER_PIXEL = 100  # per photograph kept: render film, float64 radiance, exposure temporaries


@dataclass(frozen=True)
class Band:
    """A horizontal band of the cylinder between heights ``y0 < y1`` (mm) with one BSDF."""

    name: str
    bsdf: Mapping[str, Any]
    y0: float
    y1: float


@dataclass(frozen=True)
class SimulateOptions:
    """How to render and expose the photographs.

    ``exposure``: ``"auto"`` puts the brightest pixel of each photograph at ``peak`` of full
    scale; a number is the gain in counts per unit radiance (the lamp gives irradiance 1 at
    its distance, so the white's peak radiance is about ``rho / pi``). ``noise``: shot noise
    with ``electrons_per_count`` and Gaussian read noise of ``read_noise`` counts.
    """

    width: int = 600
    height: int = 400
    spp: int = 32
    seed: int = 1
    layout: str = "strips"
    exposure: float | str = "auto"
    peak: float = 0.9
    noise: bool = False
    electrons_per_count: float = 1.0
    read_noise: float = 3.0
    dark_offset: float = 0.0
    band_mm: float = 24.0
    gap_mm: float = 4.0
    extra: dict[str, Any] = field(default_factory=dict)
    oversample: int = 2  # film oversampling when a lens model warps the image
    brackets: tuple[float, ...] = ()  # exposure multipliers of an HDR bracket, e.g. (1, 16)
    flat_field: bool = False  # also write a flat-field frame (the vignetting)
    file_format: str = "tiff"  # or "dng": Bayer RAW with the dark offset as BlackLevel


# ---------------------------------------------------------------------- rendering
def render_bands(
    rig: Rig,
    capture: Capture,
    bands: Sequence[Band],
    opts: SimulateOptions,
    *,
    film: tuple[int, int, float, float, float] | None = None,
    spp: int | None = None,
) -> np.ndarray:
    """Radiance image ``(H, W, 3)`` (float64) of the cylinder bands under one capture's lamp.

    The camera is rolled by ``rig.roll_deg`` (its ``up`` vector turned about the view axis);
    the lamp is a point, or a sphere / disc of ``capture.lamp_diameter_mm`` with the same
    intensity toward the cylinder. ``film`` ``(W, H, cx, cy, f_px)`` replaces the rig's
    pinhole film (used to render oversampled, wider frames that a lens model then warps).
    """
    mi = _mitsuba()
    if film is None:
        w, h = opts.width, opts.height
        cx, cy = rig.principal_point_px or (w / 2.0, h / 2.0)
        f_px = rig.camera(w, h).f_px
    else:
        w, h, cx, cy, f_px = film
    # Mitsuba shifts the image by (offset x W, offset y H) toward -x / -y (checked by a test)
    pp_x, pp_y = (w / 2.0 - cx) / w, (h / 2.0 - cy) / h
    fov = rig.fov_deg if film is None and rig.fov_deg is not None else None
    if fov is None:
        fov = math.degrees(2 * math.atan(w / 2 / f_px))
    ox, oy = rig.camera_offset_mm
    roll = math.radians(rig.roll_deg)
    T = mi.ScalarTransform4f
    scene: dict[str, Any] = {
        "type": "scene",
        "integrator": {"type": "direct"},
        "sensor": {
            "type": "perspective",
            "fov": float(fov),
            "fov_axis": "x",
            "principal_point_offset_x": float(pp_x),
            "principal_point_offset_y": float(pp_y),
            "near_clip": 1.0,
            "far_clip": 1e5,
            "to_world": T().look_at(
                origin=[ox, oy, rig.distance_mm],
                target=[ox, oy, 0.0],
                up=[-math.sin(roll), math.cos(roll), 0],
            ),
            "film": {
                "type": "hdrfilm",
                "width": int(w),
                "height": int(h),
                "rfilter": {"type": "box"},
                "pixel_format": "rgb",
            },
            "sampler": {"type": "independent", "sample_count": int(spp or opts.spp)},
        },
        "lamp": _lamp(mi, capture),
    }
    for i, band in enumerate(bands):
        scene[f"band_{i}"] = _band_shape(mi, rig, band)
    try:
        sc = _load_quietly(mi, scene, rig.semi_axes_mm is not None)
    except Exception as exc:
        raise GonioError(f"Mitsuba cannot build the rig scene: {exc}") from None
    img = mi.render(sc, seed=int(opts.seed) * 1000 + capture.index)
    return np.array(img, dtype=np.float64)[:, :, :3]


def _band_shape(mi: Any, rig: Rig, band: Band) -> dict[str, Any]:
    """One band: Mitsuba's cylinder of ``radius_mm``, or for an elliptical profile the unit
    cylinder scaled by ``(a, 1, b)``. Mitsuba transforms its points and its shading and
    geometric normals correctly under that non-uniform scale (its ``sh_normal`` /
    ``geo_normal`` AOVs equal ``(x / a^2, z / b^2)`` normalised to 1e-7, checked with
    ``tests/measure/test_measure_ellipse.py``)."""
    shape: dict[str, Any] = {
        "type": "cylinder",
        "p0": [0.0, float(band.y0), 0.0],
        "p1": [0.0, float(band.y1), 0.0],
        "radius": float(rig.radius_mm),
        "bsdf": dict(band.bsdf),
    }
    if rig.semi_axes_mm is not None:
        sa, sb = rig.semi_axes_mm
        shape["radius"] = 1.0
        shape["to_world"] = mi.ScalarTransform4f().scale([float(sa), 1.0, float(sb)])
    return shape


def _load_quietly(mi: Any, scene: dict[str, Any], quiet: bool) -> Any:
    """``mi.load_dict``; with ``quiet`` Mitsuba's warning that a cylinder's ``to_world`` has a
    non-uniform scale is silenced (it is the intended elliptical cylinder)."""
    if not quiet:
        return mi.load_dict(scene)
    logger = mi.logger() if hasattr(mi, "logger") else mi.Thread.thread().logger()
    level = logger.log_level()
    logger.set_log_level(mi.LogLevel.Error)
    try:
        return mi.load_dict(scene)
    finally:
        logger.set_log_level(level)


def _lamp(mi: Any, capture: Capture) -> dict[str, Any]:
    """A point lamp of intensity ``d^2`` (irradiance 1 at its distance), or a finite lamp of
    the same intensity toward the cylinder: a sphere (``I = L pi a^2`` in every direction) or
    a disc facing the origin (``I = L pi a^2`` along its normal)."""
    pos = [float(v) for v in capture.light_position()]
    intensity = capture.light_distance_mm**2
    if capture.lamp_diameter_mm <= 0:
        return {"type": "point", "position": pos, "intensity": {"type": "rgb", "value": intensity}}
    a = 0.5 * capture.lamp_diameter_mm
    emitter = {"type": "area", "radiance": {"type": "rgb", "value": intensity / (math.pi * a * a)}}
    if capture.lamp_shape == "sphere":
        return {"type": "sphere", "center": pos, "radius": a, "emitter": emitter}
    T = mi.ScalarTransform4f
    # Mitsuba's disk faces +z; look_at turns +z toward the target
    to_world = T().look_at(origin=pos, target=[0.0, 0.0, 0.0], up=[0, 1, 0]) @ T().scale(a)
    return {"type": "disk", "to_world": to_world, "emitter": emitter}


def band_rows(rig: Rig, capture: Capture, band: Band, w: int, h: int) -> tuple[int, int]:
    """Rows whose pixels lie inside ``band`` in every column on the cylinder (1 px margin),
    for the rig's real camera (roll and lens distortion included)."""
    from .perturb import real_point_y

    py = real_point_y(rig, w, h)
    step = float(np.nanmax(np.abs(np.diff(py, axis=0)))) if h > 1 else 0.0
    lo, hi = np.nanmin(py, axis=1), np.nanmax(py, axis=1)
    inside = (lo >= band.y0 + step) & (hi <= band.y1 - step)
    idx = np.nonzero(inside)[0]
    if idx.size < 2:
        raise GonioError(f"band {band.name!r} ({band.y0:g}..{band.y1:g} mm) covers no full row")
    return int(idx[0]), int(idx[-1]) + 1


def _expose(
    radiance: Sequence[np.ndarray], opts: SimulateOptions, rng: np.random.Generator
) -> tuple[list[np.ndarray], float, np.ndarray | None]:
    """Radiance -> 16-bit counts (gain, noise, dark offset, clipping); returns the gain."""
    if opts.exposure == "auto":
        top = max(float(np.max(r)) for r in radiance)
        if top <= 0:
            raise GonioError("the rendered photograph is black (is the cylinder lit?)")
        gain = opts.peak * (FULL_SCALE - opts.dark_offset) / top
    else:
        gain = float(opts.exposure)
    out = []
    for r in radiance:
        counts = gain * r
        if opts.noise:
            k = opts.electrons_per_count
            counts = rng.poisson(np.maximum(counts, 0.0) * k) / k
            counts = counts + rng.normal(0.0, opts.read_noise, counts.shape)
        counts = counts + opts.dark_offset
        out.append(np.clip(np.round(counts), 0, FULL_SCALE).astype(np.uint16))
    dark = None
    if opts.dark_offset > 0 or opts.noise:
        d = np.full(radiance[0].shape, opts.dark_offset)
        if opts.noise:
            d = d + rng.normal(0.0, opts.read_noise, d.shape)
        dark = np.clip(np.round(d), 0, FULL_SCALE).astype(np.uint16)
    return out, gain, dark


def simulate(
    rig: Rig,
    bsdf: Mapping[str, Any] | Sequence[Band],
    out_dir: str | Path,
    opts: SimulateOptions | None = None,
    *,
    label: str = "sample",
    stated: Rig | None = None,
) -> Path:
    """Render a capture set of ``rig`` and write images + ``rig.toml`` into ``out_dir``.

    ``bsdf`` is a Mitsuba BSDF dict (the sample; see :func:`load_bsdf_spec`) or, for the
    ``strips`` layout, a list of :class:`Band` (the one named ``"white"`` is the reference;
    the rig's ``sample_rows`` point at the first other band). Everything is rendered before
    anything is written, and the rig file is written last. Returns the rig file's path.
    """
    opts = opts or SimulateOptions()
    bands = make_bands(rig, bsdf, opts, label)
    check_outputs(rig_inputs(rig), planned_files(rig, out_dir, opts), creates_folders=True)
    radiance = render_capture_set(rig, bands, opts)
    return write_capture_set(rig, bands, radiance, out_dir, opts, stated)


def make_bands(
    rig: Rig, bsdf: Mapping[str, Any] | Sequence[Band], opts: SimulateOptions, label: str
) -> list[Band]:
    """The cylinder's bands: the sample above the horizontal plane, the white below."""
    if opts.layout not in ("strips", "separate"):
        raise GonioError(f"layout {opts.layout!r} is not 'strips' or 'separate'")
    if opts.width < 16 or opts.height < 16 or opts.spp < 1:
        raise GonioError("simulate needs width, height >= 16 and spp >= 1")
    check_integer("simulate: seed", opts.seed)
    if opts.exposure != "auto" and not (
        isinstance(opts.exposure, int | float)
        and math.isfinite(opts.exposure)
        and opts.exposure > 0
    ):
        raise GonioError(
            f"simulate: exposure {opts.exposure!r} must be 'auto' or a finite gain > 0"
        )
    if not (math.isfinite(opts.dark_offset) and 0 <= opts.dark_offset < FULL_SCALE):
        raise GonioError(
            f"simulate: dark_offset {opts.dark_offset!r} must be a finite number in [0, 65535)"
        )
    if opts.noise and opts.dark_offset < 4.0 * opts.read_noise:
        warnings.warn(
            f"simulate: read noise {opts.read_noise:g} counts with dark_offset "
            f"{opts.dark_offset:g}: counts are clipped at 0, so the dark frame's mean is biased "
            f"high (by about 0.4 x read noise at offset 0) and dark pixels come out low; "
            "give dark_offset >= 4 x read_noise",
            stacklevel=3,
        )
    photos = len(rig.captures) * (2 if opts.layout == "separate" else 1)
    what = f"{photos} photograph(s) of {opts.width} x {opts.height} pixels"
    check_memory(what, float(opts.width) * opts.height * photos * BYTES_PER_PIXEL)
    white = {"type": "diffuse", "reflectance": {"type": "rgb", "value": rig.white_reflectance}}
    return _bands(rig, bsdf, white, opts, label)


def render_capture_set(
    rig: Rig, bands: Sequence[Band], opts: SimulateOptions
) -> list[list[np.ndarray]]:
    """Radiance images per capture: ``[photo]`` (strips) or ``[sample, white]`` (separate)."""
    from .perturb import render_photo

    out = []
    for cap in rig.captures:
        if opts.layout == "strips":
            out.append([render_photo(rig, cap, bands, opts)])
        else:
            out.append(
                [
                    render_photo(rig, cap, [b for b in bands if b.name != "white"], opts),
                    render_photo(rig, cap, [b for b in bands if b.name == "white"], opts),
                ]
            )
    return out


def write_capture_set(
    rig: Rig,
    bands: Sequence[Band],
    radiance: Sequence[Sequence[np.ndarray]],
    out_dir: str | Path,
    opts: SimulateOptions,
    stated: Rig | None = None,
) -> Path:
    """Expose rendered radiance (gain, noise, dark offset, clipping) and write the set.

    The same radiance can be written several times with different exposure options. With
    ``opts.brackets`` each photograph becomes a bracket of frames at those exposure multiples
    (EXIF ExposureTime ``multiple / 100`` s; a separate white's times scaled by its gain over
    the sample's, so ``exposure_ratio = "exif"`` gives the written ratio). ``stated`` is the
    rig the written file claims (e.g. misstated distances, no roll); image rows and files are
    always the true ones.
    """
    out = Path(out_dir).resolve()
    if out.exists() and not out.is_dir():
        raise GonioError(f"{out}: exists and is not a folder")
    check_outputs(rig_inputs(rig), planned_files(rig, out, opts), creates_folders=True)
    rng = np.random.default_rng(opts.seed)
    captures = []
    files: dict[Path, tuple[np.ndarray, float | None]] = {}
    gains = []
    sample_band = next(b for b in bands if b.name != "white")
    white_band = next(b for b in bands if b.name == "white")
    mults = tuple(opts.brackets) or (1.0,)
    if opts.file_format not in ("tiff", "dng"):
        raise GonioError(f"file format {opts.file_format!r} is not 'tiff' or 'dng'")
    raw = opts.file_format == "dng"
    ext = ".dng" if raw else ".tiff"
    given = mults if raw and len(mults) > 1 else None  # RAW: the bracket's exposures in the rig
    stated_caps = (stated or rig).captures

    def expose(
        rad: np.ndarray, stem: str, ref: float | None = None
    ) -> tuple[tuple[Path, ...], float, np.ndarray | None]:
        """Write a photograph (or bracket); its EXIF ExposureTime is ``multiple / 100`` s
        times ``gain / ref`` (``ref``: the capture's sample gain), so that the EXIF of a
        separate white says its exposure relative to the sample's."""
        (img,), gain, dark = _expose([rad], opts, rng)
        scale = 1.0 if ref is None else gain / ref
        if len(mults) == 1:
            files[out / f"{stem}{ext}"] = (img, scale / 100.0)
            return (out / f"{stem}{ext}",), gain, dark
        paths = []
        for m in mults:
            frame = img if m == mults[0] else None
            if frame is None:
                (frame,), _, _ = _expose([rad], replace(opts, exposure=gain * m / mults[0]), rng)
            p = out / f"{stem}_x{m:g}{ext}"
            files[p] = (frame, m * scale / 100.0)
            paths.append(p)
        return tuple(paths), gain, dark

    for cap, said, rad in zip(rig.captures, stated_caps, radiance, strict=True):
        i = cap.index
        if opts.layout == "strips":  # one photograph, two bands of rows
            frames, gain, dark = expose(rad[0], f"capture_{i}")
            w_frames, ratio = frames, 1.0
            s_rows = band_rows(rig, cap, sample_band, opts.width, opts.height)
            w_rows = band_rows(rig, cap, white_band, opts.width, opts.height)
        else:  # separate photographs of sample and white over the same rows
            frames, gain, dark = expose(rad[0], f"sample_{i}")
            w_frames, g_w, _ = expose(rad[1], f"white_{i}", gain)
            ratio = gain / g_w
            s_rows = w_rows = (opts.height // 4, opts.height - opts.height // 4)
        new = replace(
            said,
            sample=frames[0],
            white=w_frames[0],
            sample_frames=frames if len(frames) > 1 else (),
            white_frames=w_frames if len(w_frames) > 1 else (),
            sample_exposures=given,
            white_exposures=given,
            sample_rows=s_rows,
            white_rows=w_rows,
            exposure_ratio=ratio,
            dark=None,
            white_dark=None,
        )
        gains.append(gain)
        if dark is not None and not raw:  # a DNG carries the dark offset as BlackLevel
            dark_path = out / f"dark_{i}.tiff"
            files[dark_path] = (dark, None)
            new = replace(new, dark=dark_path)
        captures.append(new)
    base = stated or rig
    flat_path = None
    if opts.flat_field:
        from .perturb import flat_field_frame

        flat_path = out / "flat_field.tiff"
        ff = flat_field_frame(rig, opts.width, opts.height) * opts.peak * FULL_SCALE
        files[flat_path] = (np.clip(np.round(ff), 0, FULL_SCALE).astype(np.uint16), None)
        base = base.with_changes(flat_field=flat_path)
    out.mkdir(parents=True, exist_ok=True)
    for path, (img, t) in files.items():
        if path.suffix == ".dng":
            write_dng16(path, img, round(opts.dark_offset), 65535, exposure_time=t)
        else:
            write_tiff16(path, img, exposure_time=t)
    # Mitsuba renders linear sRGB: that is what the photographs hold, whatever camera the
    # template describes (its characterisation is of the real camera, not of these pixels)
    new_rig = replace(
        base, captures=tuple(captures), saturation=None, channels=RENDERED_CHANNELS,
        characterisation=None,
    )  # fmt: skip
    rig_path = out / "rig.toml"
    text = rig_to_toml(new_rig, out, extra=_provenance(bands, opts, gains, rig, base))
    with atomic_write(rig_path, "w") as fh:
        fh.write(text)
    return rig_path


def planned_files(rig: Rig, out_dir: str | Path, opts: SimulateOptions) -> list[Path]:
    """Every file :func:`write_capture_set` writes into ``out_dir`` (images, then rig.toml)."""
    out = Path(out_dir)
    files: list[Path] = []
    for cap in rig.captures:
        i = cap.index
        if opts.layout == "strips":
            files.append(out / f"capture_{i}.tiff")
        else:
            files += [out / f"sample_{i}.tiff", out / f"white_{i}.tiff"]
        if opts.dark_offset > 0 or opts.noise:
            files.append(out / f"dark_{i}.tiff")
    return [*files, out / "rig.toml"]


def rig_inputs(rig: Rig) -> list[Path]:
    """The rig file and every photograph it names (inputs an output must never replace)."""
    paths = [] if rig.path is None else [rig.path]
    for c in rig.captures:
        paths += [p for p in (c.sample, c.white, c.dark, c.white_dark) if p is not None]
    return paths


def _bands(
    rig: Rig,
    bsdf: Mapping[str, Any] | Sequence[Band],
    white: dict[str, Any],
    opts: SimulateOptions,
    label: str,
) -> list[Band]:
    if isinstance(bsdf, Mapping):
        if opts.layout == "separate":
            big = 10.0 * rig.radius_mm + rig.distance_mm
            return [Band(label, bsdf, -big, big), Band("white", white, -big, big)]
        g, b = opts.gap_mm / 2.0, opts.band_mm
        return [Band(label, bsdf, g, g + b), Band("white", white, -g - b, -g)]
    bands = list(bsdf)
    if opts.layout != "strips":
        raise GonioError("a list of bands needs the 'strips' layout")
    if sum(b.name == "white" for b in bands) != 1 or len(bands) < 2:
        raise GonioError("bands need exactly one named 'white' and at least one sample")
    return bands


def _provenance(
    bands: Sequence[Band],
    opts: SimulateOptions,
    gains: Sequence[float],
    true_rig: Rig,
    template: Rig,
) -> dict[str, Any]:
    """The ``[simulate]`` section: how these photographs were made (ignored by measure)."""
    info = {
        "channels": RENDERED_CHANNELS,
        "template_camera": {
            "channels": template.channels,
            "characterisation": template.characterisation,
        },
        "true_rig": _true_rig_summary(true_rig),
        "brackets": list(opts.brackets),
        "bands": [{"name": b.name, "bsdf": dict(b.bsdf), "y_mm": [b.y0, b.y1]} for b in bands],
        "width": opts.width,
        "height": opts.height,
        "spp": opts.spp,
        "seed": opts.seed,
        "layout": opts.layout,
        "noise": opts.noise,
        "dark_offset": opts.dark_offset,
        "gain_counts_per_radiance": list(gains),
    }
    return {"simulate": {"info": json.dumps(info, default=str)}}


def _true_rig_summary(rig: Rig) -> dict[str, Any]:
    """The rendered (true) geometry, for tests that check what calibration recovers."""
    return {
        "distance_mm": rig.distance_mm,
        "radius_mm": rig.radius_mm,
        "semi_axes_mm": None if rig.semi_axes_mm is None else list(rig.semi_axes_mm),
        "camera_offset_mm": list(rig.camera_offset_mm),
        "principal_point_px": list(rig.principal_point_px or ()),
        "roll_deg": rig.roll_deg,
        "distortion": list(rig.distortion),
        "vignetting": list(rig.vignetting),
        "captures": [
            {
                "theta_l_deg": c.theta_l_deg,
                "phi_l_deg": c.phi_l_deg,
                "light_distance_mm": c.light_distance_mm,
                "lamp_diameter_mm": c.lamp_diameter_mm,
                "lamp_shape": c.lamp_shape,
            }
            for c in rig.captures
        ],
    }
