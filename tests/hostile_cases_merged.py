"""Hostile-input cases for the commands merged later (issue 16): ``gonio color``,
``characterise``, ``calibrate``, ``plan`` and ``export --to/--all``.

Same :class:`~hostile_setups.Case` rows and workspace as :mod:`hostile_cases` (kept apart so
each file stays short); ``test_hostile_corpus.py`` runs both tables.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from hostile_setups import (
    CAPTURE,
    OVERWRITE,
    RIG_HEAD,
    Case,
    _folder,
    _image,
    _multi,
    _rig,
    _symlink,
    _text,
)

UNWRITABLE = "not writable"


def _mono(name: str) -> Callable[[Path], None]:
    """``name``: the red channel of ``s.tiff`` alone, a 1-channel photograph."""

    def setup(d: Path) -> None:
        import tifffile

        tifffile.imwrite(d / name, tifffile.imread(d / "s.tiff")[..., 0])

    return setup


MERGED_CASES: list[Case] = [
    # ---- gonio color
    Case("color-out-is-table", ("color", "t.csv", "-o", "t.csv"), ("t.csv", OVERWRITE)),
    Case(
        "color-out-is-reference",
        ("color", "mat.json", "--reference", "t.csv", "-o", "t.csv"),
        ("t.csv", OVERWRITE),
    ),
    Case(
        "color-plot-symlink",
        ("color", "mat.json", "--plot", "p.png"),
        ("p.png", OVERWRITE, "mat.json"),
        _symlink("p.png", "mat.json"),
    ),
    Case(
        "color-out-is-folder",
        ("color", "mat.json", "-o", "d.csv"),
        ("d.csv", "folder"),
        _folder("d.csv"),
    ),
    Case(
        "color-table-tolerance-nan",
        ("color", "t.csv", "--table-tolerance", "nan"),
        ("--table-tolerance nan", "finite"),
    ),
    Case(
        "color-tolerance-nan",
        ("color", "mat.json", "--reference", "mat.json", "--tolerance", "nan"),
        ("--tolerance", "dE00"),
    ),
    Case("color-missing-source", ("color", "nope.json"), ("nope.json", "no such")),
    Case(
        "color-geometry-below-horizon",
        ("color", "mat.json", "--geometry", "45as999"),
        ("45as999", "horizon"),
    ),
    Case(
        "color-corrupt-characterisation",
        ("color", "mat.json", "--characterisation", "bad.json"),
        ("bad.json", "JSON"),
        _text("bad.json", "{"),
    ),
    Case("color-observer-bad", ("color", "mat.json", "--observer", "7"), ("observer '7'",)),
    Case(
        "color-reciprocity-of-a-table",
        ("color", "t.csv", "--reciprocity"),
        ("t.csv", "--reciprocity needs a material"),
    ),
    Case(
        "color-nbrdf-unknown-option",
        ("color", "nbrdf:pearl-paint#recip"),
        ("nbrdf:pearl-paint#recip", "unknown option '#recip'"),
    ),
    Case(
        "color-reciprocal-not-bool",
        ("color", "r.json", "--reciprocity"),
        ("r.json", "'reciprocal'", "true or false"),
        _text(
            "r.json",
            '{"gonio_material": 1, "model": "nbrdf", "source": "pearl-paint", "reciprocal": 1}',
        ),
    ),
    # ---- gonio characterise
    Case(
        "characterise-out-symlink-to-input",
        ("characterise", "mat.json", "-o", "l.json"),
        ("l.json", OVERWRITE, "mat.json"),
        _symlink("l.json", "mat.json"),
    ),
    Case(
        "characterise-corrupt-sensitivities",
        ("characterise", "bad.json", "-o", "m.json"),
        ("bad.json", "JSON"),
        _text("bad.json", "{"),
    ),
    Case(
        "characterise-method-bad",
        ("characterise", "-o", "m.json", "--method", "foo"),
        ("'foo'", "lstsq"),
    ),
    Case(
        "characterise-illuminant-bad",
        ("characterise", "-o", "m.json", "--rig-illuminant", "XX"),
        ("illuminant 'XX'",),
    ),
    Case("characterise-out-suffix", ("characterise", "-o", "m.txt"), ("m.txt", ".json")),
    # ---- gonio calibrate
    Case(
        "calibrate-out-is-rig", ("calibrate", "rig.toml", "-o", "rig.toml"), ("rig.toml", OVERWRITE)
    ),
    Case(
        "calibrate-out-symlink-photo",
        ("calibrate", "rig.toml", "-o", "c.toml"),
        ("c.toml", OVERWRITE, "s.tiff"),
        _symlink("c.toml", "s.tiff"),
    ),
    Case("calibrate-fit-unknown", ("calibrate", "rig.toml", "--fit", "foo"), ("foo", "roll")),
    Case("calibrate-fit-empty", ("calibrate", "rig.toml", "--fit", ","), ("--fit ','",)),
    Case(
        "calibrate-corrupt-rig",
        ("calibrate", "bad.toml"),
        ("bad.toml", "TOML"),
        _text("bad.toml", "[camera"),
    ),
    Case(
        "calibrate-missing-photo",
        ("calibrate", "bad.toml"),
        ("bad.toml", "nope.tiff"),
        _rig("bad.toml", capture=CAPTURE.replace('"s.tiff"', '"nope.tiff"')),
    ),
    Case(
        "calibrate-dark-depth",  # not checked: calibrated on 8-bit dark values under 16-bit ones
        ("calibrate", "bad.toml", "-o", "c.toml"),
        ("capture 1 (theta_l -20)", "d8.tiff", "depth uint8 differs"),
        _multi(
            _image("d8.tiff", lambda a: (a // 257).astype(np.uint8)),
            _rig("bad.toml", capture=CAPTURE + 'dark = "d8.tiff"\n'),
        ),
    ),
    Case("calibrate-out-suffix", ("calibrate", "rig.toml", "-o", "c.txt"), ("c.txt", ".toml")),
    Case(
        "calibrate-checkerboard-not-found",
        ("calibrate", "rig.toml", "-o", "c.toml", "--checkerboard", "s.tiff"),
        ("s.tiff", "checkerboard of 9x6 inner corners not found"),
    ),
    Case(
        "calibrate-checkerboard-missing",
        ("calibrate", "rig.toml", "-o", "c.toml", "--checkerboard", "nope.tiff"),
        ("nope.tiff",),
    ),
    Case(
        "calibrate-pattern-bad",
        ("calibrate", "rig.toml", "-o", "c.toml", "--checkerboard", "s.tiff", "--pattern", "9-6"),
        ("--pattern '9-6'", "COLUMNSxROWS"),
    ),
    # ---- gonio plan
    Case("plan-out-is-rig", ("plan", "rig.toml", "-o", "rig.toml"), ("rig.toml", OVERWRITE)),
    Case(
        "plan-plot-symlink-photo",
        ("plan", "rig.toml", "--plot", "p.png"),
        ("p.png", OVERWRITE, "w.tiff"),
        _symlink("p.png", "w.tiff"),
    ),
    Case("plan-tol-nan", ("plan", "rig.toml", "--tol", "nan"), ("tolerance nan",)),
    Case("plan-tol-inf", ("plan", "rig.toml", "--tol", "inf"), ("tolerance inf",)),
    Case("plan-size-tiny", ("plan", "rig.toml", "--size", "0x0"), ("image size 0x0", "16x16")),
    Case("plan-size-text", ("plan", "rig.toml", "--size", "axb"), ("--size 'axb'", "WxH")),
    Case(
        "plan-size-huge",
        ("plan", "rig.toml", "--size", "1000000000x400"),
        ("1000000000x400", "GONIO_MAX_SAMPLES"),
    ),
    Case("plan-geometries-bogus", ("plan", "rig.toml", "--geometries", "bogus"), ("'bogus'",)),
    Case(
        "plan-corrupt-rig",
        ("plan", "bad.toml"),
        ("bad.toml", "[camera] fov_deg = 'wide'"),
        _rig("bad.toml", RIG_HEAD.replace("fov_deg = 8.5", 'fov_deg = "wide"')),
    ),
    # ---- gonio measure: photographs that were measured quietly or with a 3-line error
    Case(
        "image-sample-monochrome",
        ("measure", "bad.toml", "-o", "m.csv"),
        ("capture 1 (theta_l -20)", "s1.tiff", "1-channel"),
        _multi(_mono("s1.tiff"), _rig("bad.toml", capture=CAPTURE.replace("s.tiff", "s1.tiff"))),
    ),
    Case(
        "image-white-empty",
        ("measure", "bad.toml", "-o", "m.csv"),
        ("capture 1 (theta_l -20)", "e.tiff", "empty file"),
        _multi(_text("e.tiff", ""), _rig("bad.toml", capture=CAPTURE.replace("w.tiff", "e.tiff"))),
    ),
    # ---- gonio export --to / --all
    Case("export-to-unknown", ("export", "mat.json", "--to", "bogus", "-o", "s.xml"), ("'bogus'",)),
    Case(
        "export-all-not-a-folder",
        ("export", "mat.json", "--all", "-o", "mat.json"),
        ("mat.json", "not a folder", "--all"),
    ),
    Case(
        "export-all-index-is-input",
        ("export", "mat.json", "--all", "-o", "o"),
        ("o/index.html", OVERWRITE, "mat.json"),
        lambda d: (d / "o").mkdir() or (d / "o" / "index.html").symlink_to("../mat.json"),
    ),
    # ---- gonio select: candidates and outputs checked before any fit
    Case("select-unknown-model", ("select", "t.csv", "-m", "abc,bogus"), ("'bogus'",)),
    Case("select-model-twice", ("select", "t.csv", "-m", "abc,abc"), ("named twice",)),
    Case("select-out-is-table", ("select", "t.csv", "-m", "abc", "-o", "t.csv"), ("t.csv",)),
    Case("select-bad-smoothness", ("select", "t.csv", "-m", "abc", "--smoothness", "x"), ("'x'",)),
    Case(
        "fit-smoothness-not-a-table",
        ("fit", "t.csv", "-m", "abc", "--smoothness", "auto", "-o", "m.json"),
        ("colour-table models",),
    ),
    Case(
        "fit-smoothness-negative",
        ("fit", "t.csv", "-m", "abc_table2", "--smoothness", "-1e-7", "-o", "m.json"),
        ("positive number",),
    ),
    # ---- outputs into a folder that may not be written
    *[
        Case(f"unwritable-{name}", args, ("ro", UNWRITABLE), readonly=True)
        for name, args in (
            ("color", ("color", "mat.json", "-o", "ro/c.csv")),
            ("color-plot", ("color", "mat.json", "--plot", "ro/c.png")),
            ("characterise", ("characterise", "-o", "ro/m.json")),
            ("calibrate", ("calibrate", "rig.toml", "-o", "ro/c.toml")),
            ("plan", ("plan", "rig.toml", "-o", "ro/p.toml")),
            ("plan-plot", ("plan", "rig.toml", "--plot", "ro/p.png")),
            ("export-all", ("export", "mat.json", "--all", "-o", "ro")),
            ("export-to", ("export", "mat.json", "--to", "gltf", "-o", "ro/s.gltf")),
            ("select", ("select", "t.csv", "-m", "abc", "-o", "ro/m.json")),
        )
    ],
]
