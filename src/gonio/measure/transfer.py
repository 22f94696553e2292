"""The tone curve a TIFF or PNG file declares: is it linear, or gamma-encoded?

A raw converter's "16-bit TIFF" export, or a PNG saved by an image editor, is usually
gamma-encoded (sRGB, Adobe RGB, ProPhoto tone curves): its values are not proportional to
radiance, so Eq. 7's ratio of sample and white would be wrong by a power of about 2.2. Such
files say so in their metadata, which :func:`declared_gamma` reads:

* an ICC profile (TIFF tag 34675 ``InterColorProfile``, PNG ``iCCP``): the ``gTRC`` (or grey
  ``kTRC``) tag, a ``curv`` (0 entries: identity; 1 entry: a gamma in u8Fixed8; more: a
  table, linear when its entries are evenly spaced) or a ``para`` parametric curve (its first
  parameter is the gamma, s15Fixed16);
* PNG ``sRGB`` (the sRGB curve) and ``gAMA`` (the file gamma x 100000; 100000 = linear).

Files without such metadata (what cameras' linear TIFFs, ``gonio simulate`` and most
scientific cameras write) are taken as linear.
"""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import numpy as np

__all__ = ["declared_gamma", "icc_gamma"]

LINEAR_TOL = 0.02  # a declared gamma within this of 1 is linear


def icc_gamma(icc: bytes) -> float | None:
    """The gamma of an ICC profile's green (or grey) tone curve: 1 for an identity or an
    evenly spaced table, about 2.2 for sRGB-like curves, None if the profile has no curve."""
    if len(icc) < 132:
        return None
    (count,) = struct.unpack(">I", icc[128:132])
    tags = {}
    for i in range(min(count, 200)):
        base = 132 + 12 * i
        if base + 12 > len(icc):
            break
        sig, off, size = struct.unpack(">4sII", icc[base : base + 12])
        tags[sig] = icc[off : off + size]
    trc = tags.get(b"gTRC") or tags.get(b"kTRC")
    if trc is None or len(trc) < 12:
        return None
    kind = trc[:4]
    if kind == b"curv":
        (n,) = struct.unpack(">I", trc[8:12])
        if n == 0:
            return 1.0
        if n == 1 and len(trc) >= 14:
            return struct.unpack(">H", trc[12:14])[0] / 256.0
        table = np.frombuffer(trc[12 : 12 + 2 * n], dtype=">u2").astype(np.float64) / 65535.0
        if table.size < 2:
            return None
        x = np.linspace(0.0, 1.0, table.size)
        mid = table.size // 2  # the exponent that maps the middle entry, as a gamma
        if np.allclose(table, x, atol=2e-3):
            return 1.0
        if 0.0 < table[mid] < 1.0:
            return float(np.log(table[mid]) / np.log(x[mid]))
        return None
    if kind == b"para" and len(trc) >= 16:
        return struct.unpack(">i", trc[12:16])[0] / 65536.0
    return None


def declared_gamma(path: Path, kind: str, tiff_tags: dict[str, object] | None = None) -> str | None:
    """A description of the non-linear tone curve the file declares (e.g. ``"an ICC profile
    with gamma 2.2"``), or None when it declares none or a linear one. ``kind`` is the
    image format (``tiff``, ``png``); ``tiff_tags`` the first page's tags by name."""
    if kind == "tiff":
        icc = (tiff_tags or {}).get("InterColorProfile")
        if isinstance(icc, bytes | bytearray):
            return _nonlinear("an ICC profile", icc_gamma(bytes(icc)))
        return None
    if kind == "png":
        return _png_gamma(path.read_bytes())
    return None


def _nonlinear(what: str, gamma: float | None) -> str | None:
    if gamma is None or abs(gamma - 1.0) <= LINEAR_TOL:
        return None
    return f"{what} with gamma {gamma:.3g}"


def _png_gamma(data: bytes) -> str | None:
    """The PNG chunks before the image data: iCCP, then sRGB, then gAMA."""
    pos, found = 8, {}
    while pos + 8 <= len(data):
        (length,), name = struct.unpack(">I", data[pos : pos + 4]), data[pos + 4 : pos + 8]
        if name == b"IDAT":
            break
        found[name] = data[pos + 8 : pos + 8 + length]
        pos += 12 + length
    if b"iCCP" in found:
        chunk = found[b"iCCP"]
        end = chunk.find(b"\0")
        try:
            icc = zlib.decompress(chunk[end + 2 :])
        except zlib.error:
            return None
        return _nonlinear("an ICC profile (iCCP)", icc_gamma(icc))
    if b"sRGB" in found:
        return "the sRGB tone curve (sRGB chunk)"
    if b"gAMA" in found and len(found[b"gAMA"]) == 4:
        (g,) = struct.unpack(">I", found[b"gAMA"])
        return _nonlinear("a gAMA chunk", 100000.0 / g if g else None)
    return None
