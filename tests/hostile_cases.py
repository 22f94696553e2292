"""The table of hostile and careless inputs run by ``test_hostile_corpus.py`` (issue 16).

Each :class:`~hostile_setups.Case` is one ``gonio ...`` invocation (paths relative to the
workspace, see ``test_hostile_corpus.workspace``) after its ``setup`` (built from
:mod:`hostile_setups`) has planted the bad input. To cover a new command, add rows to
:data:`CASES`.
"""

from __future__ import annotations

import shutil

import numpy as np

from hostile_setups import (
    CAPTURE,
    OVERWRITE,
    RIG_HEAD,
    Case,
    _deep,
    _float_dark,
    _folder,
    _gcms,
    _image,
    _jpeg,
    _loop,
    _material,
    _multi,
    _npz,
    _parquet,
    _rig,
    _symlink,
    _text,
    _zero_table,
)

CASES: list[Case] = [
    # ---- outputs that would replace an input (resolved paths, symlinks followed)
    Case("fit-out-is-table", ("fit", "t.csv", "-o", "t.csv"), ("t.csv", "material")),
    Case("fit-out-is-sidecar", ("fit", "t.csv", "-o", "t.csv.meta.json"), (OVERWRITE,)),
    Case(
        "fit-out-symlink-to-table",
        ("fit", "t.csv", "-o", "link.json"),
        ("link.json", OVERWRITE, "t.csv"),
        _symlink("link.json", "t.csv"),
    ),
    Case(
        "fit-out-is-folder",
        ("fit", "t.csv", "-o", "d.json"),
        ("d.json", "folder"),
        _folder("d.json"),
    ),
    Case(
        "fit-out-missing-folder", ("fit", "t.csv", "-o", "nope/m.json"), ("nope", "does not exist")
    ),
    Case(
        "eval-predict-is-table", ("eval", "mat.json", "t.csv", "--predict", "t.csv"), (OVERWRITE,)
    ),
    Case(
        "eval-predict-suffix",
        ("eval", "mat.json", "t.csv", "--predict", "p.txt"),
        ("p.txt", ".txt"),
    ),
    Case(
        "merl-write-onto-material",
        ("merl", "--write", "mat.json", "-o", "mat.json"),
        ("mat.json", ".binary"),
    ),
    Case(
        "merl-write-symlink",
        ("merl", "--write", "mat.json", "-o", "m.binary"),
        ("m.binary", OVERWRITE, "mat.json"),
        _symlink("m.binary", "mat.json"),
    ),
    Case("gcms-out-is-input", ("gcms", "e.csv", "-o", "e.csv"), ("e.csv", OVERWRITE), _gcms),
    Case(
        "gcms-two-outputs-collide",
        ("gcms", "e.csv", "-o", "t2.csv", "--spectral-out", "t2.csv"),
        ("t2.csv", "same file"),
        _gcms,
    ),
    Case(
        "simulate-into-rig-folder",
        ("simulate", "rig.toml", "-m", "mat.json", "-o", "."),
        ("rig.toml", OVERWRITE),
    ),
    Case(
        "measure-out-symlink",
        ("measure", "rig.toml", "-o", "x.csv"),
        ("x.csv", OVERWRITE, "s.tiff"),
        _symlink("x.csv", "s.tiff"),
    ),
    Case(
        "measure-plot-is-file",
        ("measure", "rig.toml", "-o", "m.csv", "--plot", "mat.json"),
        ("mat.json", "folder"),
    ),
    Case(
        "render-out-symlink",
        ("render", "mat.json", "-o", "r.png"),
        ("r.png", OVERWRITE),
        _symlink("r.png", "mat.json"),
    ),
    Case(
        "export-out-symlink",
        ("export", "mat.json", "-o", "s.py"),
        ("s.py", OVERWRITE),
        _symlink("s.py", "mat.json"),
    ),
    # ---- numeric options
    Case("fit-restarts-0", ("fit", "t.csv", "--restarts", "0"), ("--restarts 0", ">= 1")),
    Case("fit-restarts-neg", ("fit", "t.csv", "--restarts", "-2"), ("--restarts -2",)),
    Case(
        "fit-retry-at-bound-neg",
        ("fit", "t.csv", "--retry-at-bound", "-1"),
        ("--retry-at-bound -1", ">= 0"),
    ),
    Case(
        "fit-footprint-without-columns",
        ("fit", "t.csv", "--optimizer", "hybrid", "--footprint"),
        ("footprint", "gonio measure"),
    ),
    Case(
        "fit-starts-neg",
        ("fit", "t.csv", "--optimizer", "nelder-mead", "--starts", "-1"),
        ("--starts -1",),
    ),
    Case("fit-seed-neg", ("fit", "t.csv", "--seed", "-1"), ("--seed -1", ">= 0")),
    Case(
        "fit-table-model-bounds",
        ("fit", "t.csv", "--model", "ggx_table2", "--bounds", "merl", "-o", "m.json"),
        ("colour-table model ggx_table2", "bounds"),
    ),
    Case(
        "fit-table-model-nelder-mead",
        ("fit", "t.csv", "--model", "abc_table", "--optimizer", "nelder-mead", "-o", "m.json"),
        ("colour-table model abc_table", "optimizer 'nelder-mead'"),
    ),
    Case(
        "fit-table-model-theta-l-absent",
        ("fit", "t.csv", "--model", "abc_table", "--theta-l", "-33", "-o", "m.json"),
        ("theta_l -33", "the table has theta_l"),
    ),
    Case(
        "fit-population-huge",
        ("fit", "t.csv", "--population", "100000000000"),
        ("population 100000000000", "memory budget"),
    ),
    Case("fit-population-1", ("fit", "t.csv", "--population", "1"), ("--population 1",)),
    Case(
        "sample-seed-neg",
        ("sample", "mat.json", "-o", "o.csv", "--noise", "0.1", "--seed", "-1"),
        ("--seed -1",),
    ),
    Case(
        "sample-noise-nan",
        ("sample", "mat.json", "-o", "o.csv", "--noise", "nan"),
        ("noise", "nan"),
    ),
    Case(
        "sample-theta-l-140",  # beyond the rig's |theta_l| < 135 (95 is a valid capture)
        ("sample", "mat.json", "-o", "o.csv", "--capture", "--theta-l", "140"),
        ("theta_l 140", "(-135, 135)"),
    ),
    Case(
        "sample-points-neg",
        ("sample", "mat.json", "-o", "o.csv", "--capture", "--points", "-5"),
        ("--points -5",),
    ),
    Case(
        "sample-points-huge",
        ("sample", "mat.json", "-o", "o.csv", "--capture", "--points", "1000000000"),
        ("1000000000 points", "GONIO_MAX_SAMPLES"),
    ),
    Case(
        "sample-step-nan", ("sample", "mat.json", "-o", "o.csv", "--step", "nan"), ("step", "nan")
    ),
    Case(
        "sample-step-tiny",
        ("sample", "mat.json", "-o", "o.csv", "--step", "1e-4"),
        ("step 0.0001", "limit"),
    ),
    Case("sample-out-suffix", ("sample", "mat.json", "-o", "o.json"), ("o.json", ".json")),
    Case(
        "merl-step-tiny",
        ("merl", "nope.binary", "--in-plane", "--step", "1e-6", "-o", "o.csv"),
        ("step 1e-06", "limit"),
    ),
    Case(
        "simulate-exposure-neg",
        ("simulate", "rig.toml", "-m", "mat.json", "-o", "sim", "--exposure", "-5"),
        ("--exposure -5",),
    ),
    Case(
        "simulate-exposure-nan",
        ("simulate", "rig.toml", "-m", "mat.json", "-o", "sim", "--exposure", "nan"),
        ("--exposure nan",),
    ),
    Case(
        "simulate-exposure-inf",
        ("simulate", "rig.toml", "-m", "mat.json", "-o", "sim", "--exposure", "inf"),
        ("--exposure inf",),
    ),
    Case(
        "simulate-dark-nan",
        ("simulate", "rig.toml", "-m", "mat.json", "-o", "sim", "--dark-offset", "nan"),
        ("--dark-offset nan",),
    ),
    Case(
        "simulate-seed-neg",
        ("simulate", "rig.toml", "-m", "mat.json", "-o", "sim", "--seed", "-1"),
        ("--seed -1",),
    ),
    Case(
        "simulate-huge",
        (
            "simulate",
            "rig.toml",
            "-m",
            "mat.json",
            "-o",
            "sim",
            "--width",
            "200000",
            "--height",
            "100000",
        ),
        ("200000 x 100000", "memory budget"),
    ),
    Case("render-seed-neg", ("render", "mat.json", "-o", "r.png", "--seed", "-1"), ("--seed -1",)),
    Case("export-spp-0", ("export", "mat.json", "-o", "s.xml", "--spp", "0"), ("--spp 0",)),
    # ---- materials
    Case(
        "mat-params-null",
        ("eval", "bad.json", "t.csv"),
        ("bad.json", "parameters", "NoneType"),
        _material("bad.json", parameters=None),
    ),
    Case(
        "mat-params-list",
        ("eval", "bad.json", "t.csv"),
        ("bad.json", "parameters", "list"),
        _material("bad.json", parameters=[1, 2]),
    ),
    Case(
        "mat-params-string",
        ("eval", "bad.json", "t.csv"),
        ("bad.json", "parameters", "str"),
        _material("bad.json", parameters="kd"),
    ),
    Case(
        "mat-param-dict",
        ("eval", "bad.json", "t.csv"),
        ("bad.json", "'B'", "not a number"),
        _material("bad.json", B={"x": 1}),
    ),
    Case(
        "mat-provenance-null",
        ("eval", "bad.json", "t.csv"),
        ("bad.json", "provenance"),
        _material("bad.json", provenance=None),
    ),
    Case(
        "mat-provenance-list",
        ("eval", "bad.json", "t.csv"),
        ("bad.json", "provenance"),
        _material("bad.json", provenance=[1]),
    ),
    Case(
        "mat-provenance-string",
        ("eval", "bad.json", "t.csv"),
        ("bad.json", "provenance"),
        _material("bad.json", provenance="x"),
    ),
    Case(
        "mat-name-list",
        ("eval", "bad.json", "t.csv"),
        ("bad.json", "'name'"),
        _material("bad.json", name=["x"]),
    ),
    Case("mat-deep-nesting", ("eval", "deep.json", "t.csv"), ("deep.json", "nested"), _deep),
    Case(
        "mat-kd-negative",
        ("eval", "bad.json", "t.csv"),
        ("bad.json", "'kd' = -0.1", "physical"),
        _material("bad.json", kd=[-0.1, 0.1, 0.1]),
    ),
    Case(
        "mat-B-negative",
        ("sample", "bad.json", "-o", "o.csv"),
        ("bad.json", "'B' = -5"),
        _material("bad.json", B=-5.0),
    ),
    Case(
        "mat-eta-zero",
        ("render", "bad.json", "-o", "r.png"),
        ("bad.json", "'eta' = 0"),
        _material("bad.json", eta=0.0),
    ),
    Case(
        "mat-eta-negative",
        ("export", "bad.json", "-o", "s.py"),
        ("bad.json", "'eta' = -1"),
        _material("bad.json", eta=-1.0),
    ),
    Case(
        "mat-A-huge",
        ("eval", "bad.json", "t.csv"),
        ("bad.json", "'A' = 1e+300"),
        _material("bad.json", A=1e300),
    ),
    Case(
        "report-bad-second-material",
        ("report", "mat.json", "bad.json", "t.csv", "-o", "rep"),
        ("bad.json", "'kd'"),
        _material("bad.json", kd="x"),
    ),
    Case(
        "plot-bad-material",
        ("plot", "bad.json", "t.csv", "-o", "p"),
        ("bad.json", "provenance"),
        _material("bad.json", provenance=3),
    ),
    # ---- tables
    Case(
        "csv-sidecar-list",
        ("eval", "mat.json", "s2.csv"),
        ("s2.csv.meta.json", "JSON object", "list"),
        _multi(
            lambda d: shutil.copy(d / "t.csv", d / "s2.csv"), _text("s2.csv.meta.json", "[1, 2]")
        ),
    ),
    Case(
        "csv-sidecar-string",
        ("eval", "mat.json", "s3.csv"),
        ("s3.csv.meta.json", "str"),
        _multi(lambda d: shutil.copy(d / "t.csv", d / "s3.csv"), _text("s3.csv.meta.json", '"x"')),
    ),
    Case(
        "npz-meta-list",
        ("eval", "mat.json", "b.npz"),
        ("b.npz", "JSON object"),
        _npz("b.npz", lambda c: c.update(__meta__=np.array("[1]"))),
    ),
    Case(
        "npz-meta-string",
        ("eval", "mat.json", "b.npz"),
        ("b.npz", "JSON object"),
        _npz("b.npz", lambda c: c.update(__meta__=np.array('"x"'))),
    ),
    Case(
        "npz-unequal",
        ("eval", "mat.json", "b.npz"),
        ("b.npz", "column G", "shape"),
        _npz("b.npz", lambda c: c.update(G=c["G"][:-3])),
    ),
    Case(
        "npz-2d",
        ("eval", "mat.json", "b.npz"),
        ("b.npz", "column R", "shape"),
        _npz("b.npz", lambda c: c.update(R=np.stack([c["R"], c["R"]], 1))),
    ),
    Case(
        "npz-scalar",
        ("eval", "mat.json", "b.npz"),
        ("b.npz", "column B", "shape"),
        _npz("b.npz", lambda c: c.update(B=np.array(1.0))),
    ),
    Case(
        "parquet-string-col",
        ("eval", "mat.json", "b.parquet"),
        ("b.parquet", "column R", "not numeric"),
        _parquet("b.parquet", "R", lambda n: ["x"] * n),
    ),
    Case(
        "parquet-list-col",
        ("eval", "mat.json", "b.parquet"),
        ("b.parquet", "column G", "not numeric"),
        _parquet("b.parquet", "G", lambda n: [[1.0, 2.0]] * n),
    ),
    Case("fit-all-zero", ("fit", "zero.csv"), ("channel R", "nothing to fit"), _zero_table),
    Case("eval-all-zero", ("eval", "mat.json", "zero.csv"), ("channel R", "is 0"), _zero_table),
    # ---- rigs and photographs
    Case(
        "rig-typo",
        ("measure", "bad.toml", "-o", "m.csv"),
        ("bad.toml", "[camera]", "'saturaton'", "'saturation'"),
        _rig("bad.toml", RIG_HEAD.replace("fov_deg = 8.5", "fov_deg = 8.5\nsaturaton = 5")),
    ),
    Case(
        "rig-typo-of-a-required-key",
        ("measure", "bad.toml", "-o", "m.csv"),
        ("bad.toml", "[camera] needs fov_deg", "'fov_dg'", "did you mean 'fov_deg'"),
        _rig("bad.toml", RIG_HEAD.replace("fov_deg = 8.5", "fov_dg = 8.5")),
    ),
    Case(
        "rig-typo-of-a-required-number",
        ("measure", "bad.toml", "-o", "m.csv"),
        ("bad.toml", "missing field [camera] distance_mm", "did you mean 'distance_mm'"),
        _rig("bad.toml", RIG_HEAD.replace("distance_mm", "distanse_mm", 1)),
    ),
    Case(
        "rig-unknown-capture-key",
        ("measure", "bad.toml", "-o", "m.csv"),
        ("bad.toml", "[[capture]] #1", "'lamp'"),
        _rig("bad.toml", capture=CAPTURE + "lamp = 3\n"),
    ),
    Case(
        "rig-channels-injection",
        ("simulate", "bad.toml", "-m", "mat.json", "-o", "sim"),
        ("bad.toml", "channels"),
        _rig(
            "bad.toml",
            RIG_HEAD.replace(
                "fov_deg = 8.5",
                "fov_deg = 8.5\nchannels = 'camera_rgb\"\\nsaturation = 5\\nx = \"'",
            ),
        ),
    ),
    Case(
        "rig-light-distance-huge",
        ("measure", "bad.toml", "-o", "m.csv"),
        ("bad.toml", "light_distance_mm = 1e+300"),
        _rig("bad.toml", capture=CAPTURE.replace("1000.0", "1e300")),
    ),
    Case(
        "rig-rows-overlap",
        ("measure", "bad.toml", "-o", "m.csv"),
        ("bad.toml", "overlap", "[40, 100]"),
        _rig(
            "bad.toml",
            capture=CAPTURE.replace(
                'white = "w.tiff"', "sample_rows = [10, 70]\nwhite_rows = [40, 100]"
            ),
        ),
    ),
    Case(
        "rig-symlink-loop",
        ("measure", "loop.toml", "-o", "m.csv"),
        ("loop.toml", "loop_a.tiff"),
        _loop,
    ),
    Case("image-jpeg", ("measure", "jpeg.toml", "-o", "m.csv"), ("s.jpg", "JPEG"), _jpeg),
    Case(
        "image-white-8bit",
        ("measure", "bad.toml", "-o", "m.csv"),
        ("w8.tiff", "uint8", "uint16"),
        _multi(
            _image("w8.tiff", lambda a: (a // 257).astype(np.uint8)),
            _rig("bad.toml", capture=CAPTURE.replace("w.tiff", "w8.tiff")),
        ),
    ),
    Case(
        "image-white-float",
        ("measure", "bad.toml", "-o", "m.csv"),
        ("wf.tiff", "float32"),
        _multi(
            _image("wf.tiff", lambda a: (a / 65535).astype(np.float32)),
            _rig("bad.toml", capture=CAPTURE.replace("w.tiff", "wf.tiff")),
        ),
    ),
    Case(
        "image-dark-nan",
        ("measure", "nandark.toml", "-o", "m.csv"),
        ("dark_f.tiff", "NaN"),
        _float_dark,
    ),
    # ---- outputs into a folder that may not be written (every writing command)
    *[
        Case(f"unwritable-{name}", args, ("ro", why), setup, readonly=True)
        for name, args, setup, why in (
            (
                "eval-predict",
                ("eval", "mat.json", "t.csv", "--predict", "ro/p.csv"),
                None,
                "not writable",
            ),
            ("sample", ("sample", "mat.json", "-o", "ro/o.csv"), None, "not writable"),
            ("fit", ("fit", "t.csv", "-o", "ro/m.json"), None, "not writable"),
            ("gcms", ("gcms", "e.csv", "-o", "ro/t.csv"), _gcms, "not writable"),
            (
                "gcms-spectral",
                ("gcms", "e.csv", "-o", "t2.csv", "--spectral-out", "ro/s.csv"),
                _gcms,
                "not writable",
            ),
            (
                "merl-write",
                ("merl", "--write", "mat.json", "-o", "ro/m.binary"),
                None,
                "not writable",
            ),
            (
                "merl-in-plane",
                ("merl", "x.binary", "--in-plane", "-o", "ro/o.csv"),
                None,
                "not writable",
            ),
            ("plot", ("plot", "mat.json", "t.csv", "-o", "ro/p"), None, "not writable"),
            ("report", ("report", "mat.json", "t.csv", "-o", "ro/rep"), None, "not writable"),
            ("render", ("render", "mat.json", "-o", "ro/r.png"), None, "not writable"),
            ("export", ("export", "mat.json", "-o", "ro/s.xml"), None, "not writable"),
            ("measure", ("measure", "rig.toml", "-o", "ro/m.csv"), None, "not writable"),
            (
                "measure-plot",
                ("measure", "rig.toml", "-o", "m.csv", "--plot", "ro/plots"),
                None,
                "not writable",
            ),
            (
                "simulate",
                ("simulate", "rig.toml", "-m", "mat.json", "-o", "ro/sim"),
                None,
                "not writable",
            ),
            ("study", ("study", "builtin", "-o", "ro/st"), None, "Permission denied"),
            ("demo", ("demo", "--quick", "-o", "ro/demo"), None, "Permission denied"),
        )
    ],
    # ---- an output that is an existing folder, or a sidecar that is one
    Case(
        "sample-out-is-folder",
        ("sample", "mat.json", "-o", "d.csv"),
        ("d.csv", "folder"),
        _folder("d.csv"),
    ),
    Case(
        "sample-sidecar-is-folder",
        ("sample", "mat.json", "-o", "o.csv"),
        ("o.csv.meta.json", "folder"),
        _folder("o.csv.meta.json"),
    ),
    Case(
        "export-out-is-folder",
        ("export", "mat.json", "-o", "d.xml"),
        ("d.xml", "folder"),
        _folder("d.xml"),
    ),
    Case(
        "render-out-is-folder",
        ("render", "mat.json", "-o", "d.png"),
        ("d.png", "folder"),
        _folder("d.png"),
    ),
    Case(
        "eval-predict-is-folder",
        ("eval", "mat.json", "t.csv", "--predict", "d.csv"),
        ("d.csv", "folder"),
        _folder("d.csv"),
    ),
]
