"""The hostile corpus's building blocks: :class:`Case`, the good rig and photographs, setups.

Shared by the two tables of cases run by ``test_hostile_corpus.py`` (issue 16):
:data:`hostile_cases.CASES` and :data:`hostile_cases_merged.MERGED_CASES`. A :class:`Case` is
one ``gonio ...`` invocation in a copy of the workspace of good inputs (``rig.toml`` and its
16-bit photographs from :func:`measure_files`, also used by other tests that need a
measurable rig); its ``setup`` is built from the functions here, each planting one bad input
(a text, a material with a changed field, a symlink, an image, a table, a folder) before the
command runs.
"""

from __future__ import annotations

import json
import os
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent / "measure"))  # measure_helpers, beside its tests
from measure_helpers import RIG_TEXT, lambert_image

W, H = 200, 140  # photographs of the rig (fov chosen so the cylinder spans the image)

RIG_HEAD = RIG_TEXT.lstrip("\n")  # the measurement tests' rig, as the head of rig.toml
CAPTURE = """[[capture]]
theta_l_deg = -20.0
phi_l_deg = 0.0
light_distance_mm = 1000.0
sample = "s.tiff"
white = "w.tiff"
"""


@dataclass(frozen=True)
class Case:
    """One bad invocation: ``args`` (paths relative to the workspace) after ``setup``."""

    id: str
    args: tuple[str, ...]
    needles: tuple[str, ...]
    setup: Callable[[Path], None] | None = field(default=None, compare=False)
    readonly: bool = False  # the workspace folder ``ro`` is made unwritable first


def measure_files(d: Path) -> None:
    """Write ``s.tiff``/``w.tiff`` (16-bit Lambertian photographs of sample and white, which
    ``gonio measure`` accepts) and ``rig.toml`` into ``d``."""
    from gonio.measure.images import write_tiff16
    from gonio.measure.rig import Rig

    for name, rho in (("s.tiff", 0.3), ("w.tiff", 0.7866)):
        data = lambert_image(Rig.paper(), -20.0, 0.0, W, H, [(0, H, rho)])
        write_tiff16(d / name, np.round(data).astype(np.uint16))
    (d / "rig.toml").write_text(RIG_HEAD + CAPTURE)


# ---------------------------------------------------------------------- setups
def _text(name: str, text: str) -> Callable[[Path], None]:
    return lambda d: (d / name).write_text(text)


def _material(file: str, **changes: object) -> Callable[[Path], None]:
    def setup(d: Path) -> None:
        m = json.loads((d / "mat.json").read_text())
        for k, v in changes.items():
            if k in m["parameters"]:
                m["parameters"][k] = v
            else:
                m[k] = v
        (d / file).write_text(json.dumps(m))

    return setup


def _deep(d: Path) -> None:
    (d / "deep.json").write_text("[" * 100_000 + "]" * 100_000)


def _rig(name: str, head: str = RIG_HEAD, capture: str = CAPTURE) -> Callable[[Path], None]:
    return _text(name, head + "\n" + capture)


def _symlink(name: str, target: str) -> Callable[[Path], None]:
    return lambda d: os.symlink(target, d / name)


def _loop(d: Path) -> None:
    os.symlink("loop_b.tiff", d / "loop_a.tiff")
    os.symlink("loop_a.tiff", d / "loop_b.tiff")
    (d / "loop.toml").write_text(RIG_HEAD + CAPTURE.replace('"s.tiff"', '"loop_a.tiff"'))


def _image(name: str, data: Callable[[np.ndarray], np.ndarray]) -> Callable[[Path], None]:
    def setup(d: Path) -> None:
        import tifffile

        base = tifffile.imread(d / "w.tiff")
        tifffile.imwrite(d / name, data(base), photometric="rgb")

    return setup


def _jpeg(d: Path) -> None:
    import imageio.v3 as iio

    iio.imwrite(d / "s.jpg", np.zeros((H, W, 3), np.uint8) + 100)
    (d / "jpeg.toml").write_text(RIG_HEAD + CAPTURE.replace('"s.tiff"', '"s.jpg"'))


def _float_dark(d: Path) -> None:
    import tifffile

    for name in ("s", "w"):
        tifffile.imwrite(d / f"{name}_f.tiff", tifffile.imread(d / f"{name}.tiff").astype("f4"))
    dark = np.zeros((H, W, 3), np.float32)
    dark[5, 7] = np.nan
    tifffile.imwrite(d / "dark_f.tiff", dark, photometric="rgb")
    cap = CAPTURE.replace('"s.tiff"', '"s_f.tiff"').replace('"w.tiff"', '"w_f.tiff"')
    (d / "nandark.toml").write_text(RIG_HEAD + cap + 'dark = "dark_f.tiff"\n')


def _npz(name: str, change: Callable[[dict[str, np.ndarray]], None]) -> Callable[[Path], None]:
    def setup(d: Path) -> None:
        from gonio.samples import read_table

        cols = {k: np.asarray(v) for k, v in read_table(d / "t.csv").columns().items()}
        cols["__meta__"] = np.array("{}")
        change(cols)
        np.savez(d / name, **cols)

    return setup


def _parquet(name: str, column: str, values: Callable[[int], list[object]]):
    def setup(d: Path) -> None:
        import pyarrow as pa
        import pyarrow.parquet as pq

        from gonio.samples import read_table

        cols = dict(read_table(d / "t.csv").columns())
        data: dict[str, object] = {k: np.asarray(v) for k, v in cols.items()}
        data[column] = values(len(cols["R"]))
        pq.write_table(pa.table(data), d / name)

    return setup


def _zero_table(d: Path) -> None:
    from gonio.samples import read_table

    t = read_table(d / "t.csv")
    t.with_rgb(np.zeros((len(t), 3))).write(d / "zero.csv")


def _folder(name: str) -> Callable[[Path], None]:
    def setup(d: Path) -> None:
        (d / name).mkdir()
        (d / name / "keep").write_text("x")

    return setup


def _gcms(d: Path) -> None:
    (d / "e.csv").write_text("theta_i,theta_r,500,510,520\n0,10,0.5,0.5,0.5\n0,20,0.4,0.4,0.4\n")


def _multi(*setups: Callable[[Path], None]) -> Callable[[Path], None]:
    def setup(d: Path) -> None:
        for s in setups:
            s(d)

    return setup


#: the needle of every case whose output would replace one of its inputs
OVERWRITE = "would overwrite the input"
