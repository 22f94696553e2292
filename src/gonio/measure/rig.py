"""The rig file (TOML): cylinder, camera, reference white and the captures, read and validated.

:func:`load_rig` reads the file into the types of :mod:`.rig_types` (:class:`Rig`,
:class:`Capture`, :class:`Camera`; importable from here, with the world frame they use),
:func:`rig_to_toml` (:mod:`.rig_toml`) writes one back. Every error is one :class:`RigError`
naming the file and the field; a key the reader never looked at is a typo and an error.

Example::

    [cylinder]
    radius_mm = 56.0
    # or an elliptical profile x^2/a^2 + z^2/b^2 = 1 (a along world x, across the image;
    # b along world z, toward the camera), instead of radius_mm:
    # profile = "ellipse"
    # semi_axes_mm = [56.0, 112.0]
    [camera]
    distance_mm = 1000.0
    fov_deg = 10.0            # horizontal; or focal_length_mm + pixel_pitch_um
    [white]
    reflectance = 0.7866      # Munsell N9; scalar or [r, g, b]
    [[capture]]
    theta_l_deg = 0.0
    phi_l_deg = 4.6
    light_distance_mm = 1000.0
    sample = "sample_0.tiff"
    white = "white_0.tiff"
    dark = "dark_0.tiff"      # optional
"""

from __future__ import annotations

import difflib
import math
import os
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ..limits import THETA_L_MAX
from ..table_format import CHANNEL_SPACES
from .rig_types import (
    DEFAULT_AXIS_TOLERANCE,
    DEFAULT_CLIP_MARGIN,
    DEFAULT_RADIUS_TOLERANCE,
    Camera,
    Capture,
    Rig,
    RigError,
)

__all__ = ["Camera", "Capture", "Rig", "RigError", "load_rig", "rig_to_dict", "rig_to_toml"]


# The sections whose keys are checked: a key that the reader never looked at (a typo such as
# ``saturaton``) is an error. Other sections (``[simulate]`` provenance) are ignored.
CHECKED_SECTIONS = ("cylinder", "camera", "white", "capture")
MAX_LENGTH_MM = 1e7  # 10 km: larger distances are typos (and overflow the geometry)


# ---------------------------------------------------------------------- parsing
def load_rig(path: str | os.PathLike[str], *, check_files: bool = True) -> Rig:
    """Read and validate a rig TOML file; every error names the file and the field."""
    path = Path(path)
    if not path.is_file():
        raise RigError(f"{path}: no such rig file")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise RigError(f"{path}: not a valid TOML rig file: {exc}") from None
    return rig_from_dict(data, path, check_files=check_files)


def rig_from_dict(data: Mapping[str, Any], path: Path, *, check_files: bool = True) -> Rig:
    """Validate a parsed rig mapping (``path`` is used for messages and relative paths)."""
    r = _Reader(data, path)
    radius, semi_axes = r.profile()
    distance = r.number("camera", "distance_mm", positive=True)
    if distance <= max(semi_axes or (radius,)):
        raise RigError(f"{path}: [camera] distance_mm = {distance:g} must exceed the radius")
    fov = r.number("camera", "fov_deg", required=False)
    focal = r.number("camera", "focal_length_mm", required=False, positive=True)
    pitch = r.number("camera", "pixel_pitch_um", required=False, positive=True)
    if fov is not None:
        if not 0.0 < fov < 180.0:
            raise RigError(f"{path}: [camera] fov_deg = {fov:g} must be in (0, 180) degrees")
        if focal is not None:
            raise RigError(f"{path}: [camera] give fov_deg or focal_length_mm, not both")
    elif focal is None or pitch is None:
        typo = r.typo_of(r.section("camera"), "fov_deg", "focal_length_mm", "pixel_pitch_um")
        raise RigError(
            f"{path}: [camera] needs fov_deg, or focal_length_mm together with pixel_pitch_um"
            + typo
        )
    white = r.reflectance()
    captures = r.captures(check_files)
    for cap in captures:  # the lamp (its nearest point) must be outside the cylinder
        gap = cap.light_distance_mm * math.cos(math.radians(cap.phi_l_deg))
        if gap - cap.lamp_diameter_mm / 2 <= max(semi_axes or (radius,)):
            raise RigError(
                f"{path}: [[capture]] #{cap.index + 1} light_distance_mm = "
                f"{cap.light_distance_mm:g} puts the lamp inside the cylinder ({gap:g} mm from "
                f"its axis, radius {max(semi_axes or (radius,)):g} mm); lengths are in mm"
            )
    pp = r.pair("camera", "principal_point_px")
    offset = r.pair("camera", "offset_mm") or (0.0, 0.0)
    sat = r.number("camera", "saturation", required=False, positive=True)
    margin = r.number("camera", "clip_margin", required=False)
    if margin is not None and not 0.0 <= margin < 0.5:
        raise RigError(f"{path}: [camera] clip_margin = {margin:g} must be in [0, 0.5)")
    channels = r.section("camera").get("channels", "camera_rgb")
    if channels not in CHANNEL_SPACES:
        raise RigError(
            f"{path}: [camera] channels = {channels!r} is not one of {', '.join(CHANNEL_SPACES)}"
        )
    characterisation = r.section("camera").get("characterisation")
    if characterisation is not None and not isinstance(characterisation, str):
        raise RigError(f"{path}: [camera] characterisation must be a string (a name or a file)")
    tol_axis = r.number("cylinder", "axis_tolerance", required=False, positive=True)
    tol_radius = r.number("cylinder", "radius_tolerance", required=False, positive=True)
    min_cos = r.number("cylinder", "min_cos", required=False)
    if min_cos is not None and not 0.0 <= min_cos < 1.0:
        raise RigError(f"{path}: [cylinder] min_cos = {min_cos:g} must be in [0, 1)")
    lens = r.lens_fields(check_files)
    r.check_keys()  # last: every field has been looked at
    return Rig(
        **lens,
        radius_mm=radius,
        distance_mm=distance,
        white_reflectance=white,
        captures=tuple(captures),
        fov_deg=fov,
        focal_length_mm=focal,
        pixel_pitch_um=pitch,
        principal_point_px=pp,
        camera_offset_mm=offset,
        saturation=sat,
        clip_margin=DEFAULT_CLIP_MARGIN if margin is None else margin,
        axis_tolerance=tol_axis or DEFAULT_AXIS_TOLERANCE,
        radius_tolerance=tol_radius or DEFAULT_RADIUS_TOLERANCE,
        min_cos=0.05 if min_cos is None else min_cos,
        channels=channels,
        path=path.resolve(),
        characterisation=characterisation,
        semi_axes_mm=semi_axes,
    )


class _Tracked(dict):  # type: ignore[type-arg]
    """A TOML table that records which keys the reader asked for."""

    def __init__(self, *args: Any) -> None:
        super().__init__(*args)
        self.asked: set[str] = set()

    def __getitem__(self, key: str) -> Any:
        self.asked.add(key)
        return super().__getitem__(key)

    def get(self, key: str, default: Any = None) -> Any:
        self.asked.add(key)
        return super().get(key, default)

    def __contains__(self, key: object) -> bool:
        self.asked.add(str(key))
        return super().__contains__(key)


class _Reader:
    """Field access with messages that name the file, the section and the field."""

    def numbers(self, sec: str, key: str, n_min: int, n_max: int) -> tuple[float, ...] | None:
        v = self.section(sec).get(key)
        if v is None:
            return None
        ok = isinstance(v, list) and n_min <= len(v) <= n_max
        if ok:
            ok = all(
                isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)
                for x in v
            )
        if not ok:
            raise RigError(
                f"{self.path}: [{sec}] {key} = {v!r} must be a list of {n_min} to {n_max} numbers"
            )
        return tuple(float(x) for x in v)

    def lens_fields(self, check: bool) -> dict[str, Any]:
        """Roll, lens distortion, vignetting, flat field and sensor noise of ``[camera]``."""
        out: dict[str, Any] = {}
        roll = self.number("camera", "roll_deg", required=False)
        if roll is not None:
            if abs(roll) >= 45.0:
                raise RigError(f"{self.path}: [camera] roll_deg = {roll:g} must be in (-45, 45)")
            out["roll_deg"] = roll
        dist = self.numbers("camera", "distortion", 1, 4)
        if dist is not None:
            out["distortion"] = tuple(dist) + (0.0,) * (4 - len(dist))
        vig = self.numbers("camera", "vignetting", 1, 4)
        if vig is not None:
            out["vignetting"] = vig
        flat = self.section("camera").get("flat_field")
        if flat is not None:
            out["flat_field"] = self.file(self.section("camera"), "flat_field", "[camera]", check)
        for key in ("read_noise", "electrons_per_count"):
            v = self.number("camera", key, required=False, positive=True)
            if v is not None:
                out[key] = v
        return out

    def frames(self, cap: Mapping[str, Any], key: str, where: str, check: bool) -> Any:
        """One file name, or a list of them (an HDR bracket): ``(first, frames)``."""
        v = cap.get(key)
        if not isinstance(v, list):
            return self.file(cap, key, where, check), ()
        if len(v) < 2:
            raise RigError(f"{self.path}: {where} {key} = {v!r}: a bracket needs 2 or more files")
        paths = tuple(self.file({key: x}, key, where, check) for x in v)
        return paths[0], paths

    def exposures(self, cap: Mapping[str, Any], key: str, where: str, n: int) -> Any:
        v = cap.get(key)
        if v is None or v == "exif":
            return None
        ok = isinstance(v, list) and len(v) == n
        ok = ok and all(isinstance(x, int | float) and not isinstance(x, bool) for x in v)
        if not ok or not all(math.isfinite(x) and x > 0 for x in v):
            raise RigError(
                f'{self.path}: {where} {key} = {v!r} must be "exif" or {n} positive numbers '
                "(one per frame of the bracket)"
            )
        return tuple(float(x) for x in v)

    def lamp(self, cap: Mapping[str, Any], where: str, dist: float) -> dict[str, Any]:
        out: dict[str, Any] = {}
        d = self.number(
            "capture",
            "lamp_diameter_mm",
            required=False,
            table=cap,
            where=f"{where} lamp_diameter_mm",
        )
        if d is not None:
            if d < 0 or d >= dist:
                raise RigError(
                    f"{self.path}: {where} lamp_diameter_mm = {d:g} must be >= 0 and smaller "
                    f"than the lamp distance light_distance_mm = {dist:g}"
                )
            out["lamp_diameter_mm"] = d
        shape = cap.get("lamp_shape")
        if shape is not None:
            if shape not in ("sphere", "disc"):
                raise RigError(
                    f'{self.path}: {where} lamp_shape = {shape!r} must be "sphere" or "disc"'
                )
            out["lamp_shape"] = shape
        return out

    def __init__(self, data: Mapping[str, Any], path: Path) -> None:
        data = dict(data)
        for sec in CHECKED_SECTIONS:
            v = data.get(sec)
            if isinstance(v, Mapping):
                data[sec] = _Tracked(v)
            elif sec == "capture" and isinstance(v, list):
                data[sec] = [_Tracked(c) if isinstance(c, Mapping) else c for c in v]
        self.data = data
        self.path = path
        self.base = path.parent

    def check_keys(self) -> None:
        """Refuse keys of the checked sections that no reader asked for, naming a close one."""
        for sec in CHECKED_SECTIONS:
            v = self.data.get(sec)
            tables = v if isinstance(v, list) else [v]
            for i, table in enumerate(tables):
                if not isinstance(table, _Tracked):
                    continue
                for key in dict.keys(table):
                    if key not in table.asked:
                        where = f"[[capture]] #{i + 1}" if sec == "capture" else f"[{sec}]"
                        close = difflib.get_close_matches(key, sorted(table.asked), n=1)
                        hint = f" (did you mean {close[0]!r}?)" if close else ""
                        raise RigError(f"{self.path}: {where} has an unknown key {key!r}{hint}")

    @staticmethod
    def typo_of(table: Mapping[str, Any], *keys: str) -> str:
        """`` (it has 'fov_dg': did you mean 'fov_deg'?)`` when a key of ``table`` is a close
        misspelling of one of the missing ``keys``, else ''."""
        for key in keys:
            close = difflib.get_close_matches(key, [k for k in dict.keys(table) if k != key], 1)
            if close:
                return f" (it has {close[0]!r}: did you mean {key!r}?)"
        return ""

    def section(self, name: str) -> Mapping[str, Any]:
        sec = self.data.get(name)
        if sec is None:
            return {}
        if not isinstance(sec, Mapping):
            raise RigError(f"{self.path}: [{name}] must be a table")
        return sec

    def number(
        self,
        sec: str,
        key: str,
        *,
        required: bool = True,
        positive: bool = False,
        table: Mapping[str, Any] | None = None,
        where: str | None = None,
    ) -> Any:
        src = self.section(sec) if table is None else table
        where = where or f"[{sec}] {key}"
        if key not in src:
            if required:
                raise RigError(f"{self.path}: missing field {where}{self.typo_of(src, key)}")
            return None
        v = src[key]
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise RigError(f"{self.path}: {where} = {v!r} is not a finite number")
        if positive and v <= 0:
            raise RigError(f"{self.path}: {where} = {v:g} must be > 0")
        if key.endswith("_mm") and abs(v) > MAX_LENGTH_MM:
            raise RigError(f"{self.path}: {where} = {v:g} is beyond {MAX_LENGTH_MM:g} mm")
        return float(v)

    def pair(self, sec: str, key: str) -> tuple[float, float] | None:
        v = self.section(sec).get(key)
        if v is None:
            return None
        if (
            not isinstance(v, list)
            or len(v) != 2
            or not all(isinstance(x, int | float) and not isinstance(x, bool) for x in v)
        ):
            raise RigError(f"{self.path}: [{sec}] {key} = {v!r} must be two numbers [x, y]")
        return float(v[0]), float(v[1])

    def profile(self) -> tuple[float, tuple[float, float] | None]:
        """``(radius_mm, semi_axes_mm)``: the circle's radius and None, or for
        ``profile = "ellipse"`` the half-width ``a`` and ``(a, b)``."""
        sec = self.section("cylinder")
        profile = sec.get("profile", "circle")
        if profile == "circle":
            if "semi_axes_mm" in sec:
                raise RigError(f'{self.path}: [cylinder] semi_axes_mm needs profile = "ellipse"')
            return self.number("cylinder", "radius_mm", positive=True), None
        if profile != "ellipse":
            raise RigError(
                f'{self.path}: [cylinder] profile = {profile!r} must be "circle" or "ellipse"'
            )
        if "radius_mm" in sec:
            raise RigError(
                f"{self.path}: [cylinder] an ellipse takes semi_axes_mm = [a, b], not radius_mm"
            )
        v = self.numbers("cylinder", "semi_axes_mm", 2, 2)
        if v is None or not all(0 < x <= MAX_LENGTH_MM for x in v):
            raise RigError(
                f"{self.path}: [cylinder] semi_axes_mm = {v!r} must be two positive lengths "
                "[a, b] (mm; a along x, across the image, b along z, toward the camera)"
            )
        return float(v[0]), (float(v[0]), float(v[1]))

    def reflectance(self) -> tuple[float, float, float]:
        sec = self.section("white")
        if "reflectance" not in sec:
            raise RigError(f"{self.path}: missing field [white] reflectance")
        v = sec["reflectance"]
        vals = v if isinstance(v, list) else [v]
        ok = all(isinstance(x, int | float) and not isinstance(x, bool) for x in vals)
        if not ok or len(vals) not in (1, 3):
            raise RigError(
                f"{self.path}: [white] reflectance = {v!r} must be a number or [r, g, b]"
            )
        rho = [float(x) for x in vals] * (3 if len(vals) == 1 else 1)
        if not all(0.0 < x <= 1.0 for x in rho):
            raise RigError(f"{self.path}: [white] reflectance = {v!r} must be in (0, 1]")
        return rho[0], rho[1], rho[2]

    def file(self, cap: Mapping[str, Any], key: str, where: str, check: bool) -> Path | None:
        if key not in cap:
            return None
        v = cap[key]
        if not isinstance(v, str) or not v:
            raise RigError(f"{self.path}: {where} {key} = {v!r} must be a file name")
        try:
            p = (self.base / Path(v).expanduser()).resolve()  # ~/photos as a shell reads it
        except (OSError, RuntimeError) as exc:  # symlink loop, ~user unknown
            raise RigError(f"{self.path}: {where} {key} = {v!r}: {exc}") from None
        if check and not p.is_file():
            why = "is a folder, not an image file" if p.is_dir() else "does not exist"
            raise RigError(f"{self.path}: {where} {key}: image file {p} {why}")
        return p

    def rows(self, cap: Mapping[str, Any], key: str, where: str) -> tuple[int, int] | None:
        v = cap.get(key)
        if v is None:
            return None
        if (
            not isinstance(v, list)
            or len(v) != 2
            or not all(isinstance(x, int) and not isinstance(x, bool) for x in v)
            or not 0 <= v[0] < v[1]
        ):
            raise RigError(
                f"{self.path}: {where} {key} = {v!r} must be [first, end) rows, 0 <= first < end"
            )
        return int(v[0]), int(v[1])

    def captures(self, check: bool) -> list[Capture]:
        caps = self.data.get("capture")
        if not caps:
            raise RigError(f"{self.path}: no [[capture]] entries")
        if not isinstance(caps, list):
            raise RigError(f"{self.path}: [[capture]] must be an array of tables")
        out = []
        for i, cap in enumerate(caps):
            where = f"[[capture]] #{i + 1}"
            num = lambda k, req=True, pos=False, c=cap, w=where: self.number(  # noqa: E731
                "capture", k, required=req, positive=pos, table=c, where=f"{w} {k}"
            )
            theta = num("theta_l_deg")
            phi = num("phi_l_deg", False)
            phi = 0.0 if phi is None else phi
            if not -THETA_L_MAX < theta < THETA_L_MAX or not -90.0 < phi < 90.0:
                raise RigError(
                    f"{self.path}: {where}: theta_l_deg {theta:g} / phi_l_deg {phi:g} "
                    f"must be in (-{THETA_L_MAX:g}, {THETA_L_MAX:g}) and (-90, 90)"
                )
            dist = num("light_distance_mm", True, True)
            sample, sample_frames = self.frames(cap, "sample", where, check)
            if sample is None:
                raise RigError(f"{self.path}: missing field {where} sample")
            white, white_frames = self.frames(cap, "white", where, check)
            srows = self.rows(cap, "sample_rows", where)
            wrows = self.rows(cap, "white_rows", where)
            if white is None:
                if wrows is None:
                    raise RigError(
                        f"{self.path}: {where} has no white: give white = FILE or white_rows"
                    )
                white, white_frames = sample, sample_frames
            if white == sample and (srows is None or wrows is None):
                raise RigError(
                    f"{self.path}: {where}: sample and white in one photograph need "
                    "sample_rows and white_rows"
                )
            if (
                white == sample
                and srows
                and wrows
                and max(srows[0], wrows[0]) < min(srows[1], wrows[1])
            ):
                raise RigError(
                    f"{self.path}: {where}: sample_rows {list(srows)} and white_rows "
                    f"{list(wrows)} overlap in one photograph"
                )
            ratio: float | str | None = None  # not given: 1, unless the EXIF disagrees
            if "exposure_ratio" in cap:
                er = cap["exposure_ratio"]
                ratio = "exif" if er == "exif" else num("exposure_ratio", True, True)
            out.append(
                Capture(
                    index=i,
                    theta_l_deg=theta,
                    phi_l_deg=phi,
                    light_distance_mm=dist,
                    sample=sample,
                    white=white,
                    dark=self.file(cap, "dark", where, check),
                    white_dark=self.file(cap, "white_dark", where, check),
                    sample_rows=srows,
                    white_rows=wrows,
                    exposure_ratio=ratio,
                    sample_frames=sample_frames,
                    white_frames=white_frames,
                    sample_exposures=self.exposures(
                        cap, "sample_exposures", where, len(sample_frames)
                    ),
                    white_exposures=self.exposures(
                        cap, "white_exposures", where, len(white_frames)
                    ),
                    **self.lamp(cap, where, dist),
                )
            )
        return out


from .rig_toml import rig_to_dict, rig_to_toml  # noqa: E402  (re-exported writer)
