"""Render materials in a scene, lay several out as a labelled grid, write PNG or EXR.

``render_materials(materials, scene="sphere")`` renders one image per material (for the
three-slot Cornell box, image ``i`` puts material ``(i + j) mod k`` on object ``j``, the
rotation of the paper's Fig. 1). PNG output is tonemapped sRGB with labels under each tile;
EXR output is linear radiance (tiles only).
"""

from __future__ import annotations

import io
import os
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from ..atomic import atomic_write
from ..errors import GonioError
from .plugins import mitsuba_bsdf_dict
from .scenes import build_scene, check_size_spp, get_scene
from .variant import use_mitsuba

if TYPE_CHECKING:
    from ..material import Material

__all__ = [
    "RenderResult",
    "check_output_path",
    "compose_grid",
    "render_dict",
    "render_materials",
    "to_srgb8",
    "write_image",
]

IMAGE_SUFFIXES = (".png", ".exr")


@dataclass
class RenderResult:
    """Linear RGB images ``(H, W, 3)`` float32, one per tile, with labels and timings."""

    images: list[NDArray[np.float32]]
    labels: list[str]
    scene: str
    spp: int
    size: int
    variant: str
    seconds: list[float] = field(default_factory=list)


#: most samples (Dr.Jit lanes) of one render pass: bounds its memory (a few bytes per lane)
PASS_LANES = 2**26


def _spp_chunks(spp: int, pixels: int = 1) -> list[int]:
    """``spp`` as powers of two, largest first, none above 1024 or ``PASS_LANES / pixels``."""
    top = max(min(1024, PASS_LANES // max(pixels, 1)), 1).bit_length() - 1
    chunks = [1 << top] * (spp >> top)
    rest = spp & ((1 << top) - 1)
    chunks += [1 << b for b in range(top - 1, -1, -1) if rest & (1 << b)]
    return chunks


def render_dict(scene_dict: dict[str, Any], spp: int | None = None, seed: int = 0) -> Any:
    """Load and render a Mitsuba scene dictionary -> ``(H, W, 3)`` float32 linear RGB.

    Bit-reproducible for a seed: the film uses a box filter (each sample lands in one
    pixel) and the samples are rendered in power-of-two passes, so the samples of a pixel never
    straddle two of Dr.Jit's parallel work blocks (whose atomic adds would race); passes are
    averaged in a fixed order.
    """
    mi = use_mitsuba()
    import drjit as dr

    scene = mi.load_dict(scene_dict)
    if spp is None:
        spp = int(scene.sensors()[0].sampler().sample_count())
    film = scene.sensors()[0].film().size()
    chunks = _spp_chunks(spp, int(film[0]) * int(film[1]))
    acc = None
    for k, n in enumerate(chunks):
        img = mi.render(scene, spp=n, seed=(seed + 65536 * k) % 2**32)
        dr.eval(img)
        part = np.array(img, dtype=np.float64)[..., :3] * (n / spp)
        acc = part if acc is None else acc + part
    return acc.astype(np.float32)


def render_materials(
    materials: Sequence[Material],
    scene: str = "sphere",
    spp: int = 64,
    size: int = 512,
    seed: int = 0,
) -> RenderResult:
    """Render each material (or each rotation of materials over the scene's slots)."""
    sc = get_scene(scene)
    check_size_spp(size, spp)
    if not materials:
        raise GonioError("no materials to render")
    bsdfs = [mitsuba_bsdf_dict(m) for m in materials]
    names = [m.name for m in materials]
    k = len(materials)
    jobs: list[tuple[list[dict[str, Any]], str]] = []
    if sc.slots > 1 and k > 1:
        for i in range(k):
            order = [(i + j) % k for j in range(sc.slots)]
            label = "\n".join(
                f"{slot}: {names[o]}" for slot, o in zip(sc.slot_names, order, strict=True)
            )
            jobs.append(([bsdfs[o] for o in order], label))
    else:
        jobs = [([b], n) for b, n in zip(bsdfs, names, strict=True)]
    mi = use_mitsuba()
    out = RenderResult([], [], scene, spp, size, mi.variant())
    for slot_bsdfs, label in jobs:
        t0 = time.perf_counter()
        d = build_scene(scene, slot_bsdfs, size=size, spp=spp, seed=seed)
        out.images.append(render_dict(d, spp=spp, seed=seed))
        out.seconds.append(time.perf_counter() - t0)
        out.labels.append(label)
    return out


# ------------------------------------------------------------------ images
def to_srgb8(img: NDArray[np.floating], exposure: float = 1.0) -> NDArray[np.uint8]:
    """Linear RGB -> 8-bit sRGB (clipped; IEC 61966-2-1 transfer function)."""
    x = np.clip(np.nan_to_num(np.asarray(img, dtype=np.float64) * exposure), 0.0, 1.0)
    y = np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)
    return np.round(y * 255.0).astype(np.uint8)


def compose_grid(
    images: Sequence[NDArray[np.floating]],
    labels: Sequence[str] | None = None,
    ncols: int | None = None,
    gap: int = 4,
) -> NDArray[np.uint8] | NDArray[np.float32]:
    """Tiles in rows of ``ncols``; with ``labels`` an 8-bit sRGB image with captions.

    Without labels the grid stays linear float32 (for EXR).
    """
    if not images:
        raise GonioError("no images to lay out")
    h, w = images[0].shape[:2]
    n = len(images)
    ncols = ncols or min(n, 4)
    nrows = -(-n // ncols)
    if labels is None:
        grid = np.zeros(
            (nrows * h + (nrows - 1) * gap, ncols * w + (ncols - 1) * gap, 3), np.float32
        )
        for k, im in enumerate(images):
            r, c = divmod(k, ncols)
            grid[r * (h + gap) : r * (h + gap) + h, c * (w + gap) : c * (w + gap) + w] = im
        return grid
    from PIL import Image, ImageDraw

    font_px = max(11, min(28, w // 16))
    font = caption_font(font_px)
    draw = ImageDraw.Draw(Image.new("RGB", (1, 1)))
    lines = [_wrap(draw, label, font, w - 8) for label in labels]
    line_h = int(font_px * 1.3)
    band = max(len(x) for x in lines) * line_h + int(font_px * 0.6)
    canvas = Image.new(
        "RGB",
        (ncols * w + (ncols - 1) * gap, nrows * (h + band) + (nrows - 1) * gap),
        (255, 255, 255),
    )
    draw = ImageDraw.Draw(canvas)
    for k, (im, text) in enumerate(zip(images, lines, strict=True)):
        r, c = divmod(k, ncols)
        x0, y0 = c * (w + gap), r * (h + band + gap)
        canvas.paste(Image.fromarray(to_srgb8(im)), (x0, y0))
        for i, line in enumerate(text):
            tw = draw.textlength(line, font=font)
            y = y0 + h + int(font_px * 0.3) + i * line_h
            draw.text((x0 + (w - tw) / 2, y), line, fill=(0, 0, 0), font=font)
    return np.asarray(canvas, dtype=np.uint8)


def caption_font(size: int) -> Any:
    """DejaVu Sans (shipped with matplotlib) at ``size`` pixels: PIL's bitmap default drops
    thin glyphs such as ``:`` at small sizes (``nbrdf:gold`` read as ``nbrdfgold``)."""
    from PIL import ImageFont

    try:
        from matplotlib import font_manager

        path = font_manager.findfont("DejaVu Sans", fallback_to_default=True)
        return ImageFont.truetype(path, size)
    except (ImportError, OSError, ValueError):  # pragma: no cover - no matplotlib font
        return ImageFont.load_default(size=size)


_BREAK_AFTER = " -/:_·"


def _wrap(draw: Any, text: str, font: Any, width: float) -> list[str]:
    """Caption lines of at most ``width`` pixels: every explicit line of ``text`` is kept,
    long ones break after a space, ``-``, ``/``, ``:``, ``_`` or ``·`` (or anywhere, for a
    word wider than a tile); no character is ever dropped."""
    out: list[str] = []
    for para in text.split("\n"):
        line = ""
        token = ""
        for ch in para + "\0":
            if ch != "\0":
                token += ch
            if ch in _BREAK_AFTER or ch == "\0":
                if not line or draw.textlength(line + token, font=font) <= width:
                    line += token
                else:
                    out.append(line.rstrip())
                    line = token
                token = ""
                while draw.textlength(line, font=font) > width and len(line) > 1:
                    cut = len(line) - 1
                    while cut > 1 and draw.textlength(line[:cut], font=font) > width:
                        cut -= 1
                    out.append(line[:cut])
                    line = line[cut:]
        out.append(line.rstrip())
    return out


def check_output_path(path: str | os.PathLike[str]) -> Path:
    """An image output path: ``.png`` or ``.exr`` in an existing folder."""
    path = Path(path)
    if path.suffix.lower() not in IMAGE_SUFFIXES:
        raise GonioError(
            f"{path}: output must end in .png or .exr, not {path.suffix or '(none)'!r}"
        )
    if not path.parent.is_dir():
        raise GonioError(f"{path}: folder {path.parent} does not exist")
    return path


def write_image(path: str | os.PathLike[str], img: NDArray[Any]) -> Path:
    """Write PNG (uint8 sRGB, or float linear -> sRGB) or EXR (linear float32), atomically."""
    path = check_output_path(path)
    if path.suffix.lower() == ".png":
        from PIL import Image

        arr = img if img.dtype == np.uint8 else to_srgb8(img)
        buf = io.BytesIO()
        Image.fromarray(arr).save(buf, format="PNG")
        with atomic_write(path, "wb") as fh:
            fh.write(buf.getvalue())
        return path
    if img.dtype == np.uint8:
        raise GonioError(f"{path}: EXR needs a linear image, not 8-bit sRGB")
    mi = use_mitsuba()
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=".exr")
    os.close(fd)
    try:
        mi.Bitmap(np.ascontiguousarray(img, dtype=np.float32)).write(tmp)
        os.replace(tmp, path)
    finally:
        Path(tmp).unlink(missing_ok=True)
    return path
