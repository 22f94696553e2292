"""Benchmark (fidelity, not speed): ``gonio export --all`` of the shipped materials and a fit.

For each of the seven shipped neural BRDFs (RGL/MERL-like, ``nbrdf:NAME``), one *measured
fit* (ABC fitted to a simulated cylinder capture of ``nbrdf:blue-metallic-paint`` with 3 %
noise, the table attached as its data) and two thin-film materials (``thin_film``, a 400 nm film
of index 1.6 on glass and on a metal: glTF and OpenPBR then carry the film where it beats the
film-less fit, and the row after theirs says which), run :func:`gonio.export.export_all` and
check every written file with its own library, independently of gonio's readers:

* ``pygltflib`` loads the ``.gltf`` (one material, one mesh);
* ``MaterialX`` reads the ``.mtlx`` and ``Document.validate()`` passes against its libraries;
* ``usd-core`` opens the ``.usda`` stage and finds a ``UsdPreviewSurface`` shader;
* plain Mitsuba 3 renders the native ``.xml`` in a subprocess that never imports gonio.

Prints one row per (material, target): M2 of the read-back file against the data next to
the source model's M2, and ΔE00 (max over ASTM E2194, with the geometry); writes
``benchmarks/results/bench_export.json``.

Usage: ``python benchmarks/bench_export.py [--quick] [--film fitted]`` (``--quick``: two
materials + the fit; ``--film``: how the films reach glTF / OpenPBR, ``gonio export --film``).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

import numpy as np

from gonio.export import export_all
from gonio.material import Material, load_material
from gonio.samples import SampleTable, capture_geometry

sys.path.insert(0, str(Path(__file__).parent))
from allocator import steady_allocator
from record import write_result

NBRDF = [
    "blue-metallic-paint", "cc-ibiza-sunset", "gold-metallic-paint", "irid-flake-paint1",
    "paper-white", "pearl-paint", "spectralon",
]  # fmt: skip

PLAIN_MITSUBA = """
import sys
import mitsuba as mi
mi.set_variant("scalar_rgb")
img = mi.render(mi.load_file(sys.argv[1]))
assert not any(k.startswith("gonio") for k in sys.modules), "gonio was imported"
import numpy as np
a = np.array(img)
print(float(a.mean()))
"""


def measured_fit(folder: Path) -> Material:
    """ABC fitted to a noisy simulated cylinder capture, with the capture as its data."""
    from gonio.fit import fit

    truth = load_material("nbrdf:blue-metallic-paint")
    rng = np.random.default_rng(7)
    wi, wo, tl = capture_geometry(points=200)
    fr = truth.evaluate(wi, wo) * rng.lognormal(0.0, 0.03, size=(len(wi), 3))
    table = SampleTable.from_vectors(
        wi, wo, fr, theta_l=tl, meta={"channels": truth.channels, "source": "simulated"}
    )
    path = folder / "capture.csv"
    table.write(path)
    m = fit(table, model="abc", metric="m2", optimizer="hybrid", seed=1).material
    prov = {**(m.provenance or {}), "data": str(path)}
    return Material(m.model, m.params, name="abc-fit-of-bmp-capture", channels=truth.channels,
                    provenance=prov)  # fmt: skip


#: gonio thin-film materials (Eq. TF.1): a film on glass and one on a metal, exported as a
#: fitted thin_film material would be (glTF and OpenPBR can hold the film; see docs/export.md)
THIN_FILMS = {
    "film-400nm-n1.6-on-glass": {"kd": [0.05] * 3, "eta": 1.5, "kappa": 0.0},
    "film-400nm-n1.6-on-metal": {"kd": [0.0] * 3, "eta": 0.3, "kappa": 3.0},
}


def thin_film_materials() -> list[Material]:
    from gonio.models import get_model

    film = {"ks": [1.0] * 3, "alpha": 0.15, "d": 400.0, "eta_film": 1.6}
    return [
        Material(get_model("thin_film"), {**film, **base}, name=name, channels="srgb_linear")
        for name, base in THIN_FILMS.items()
    ]


def check_file(target: str, path: Path) -> str:
    """'ok' or what the target's own library said about the file."""
    try:
        if target == "gltf":
            import pygltflib

            g = pygltflib.GLTF2().load(str(path))
            assert len(g.materials) == 1 and len(g.meshes) == 1
        elif target == "openpbr":
            import MaterialX as mx

            doc = mx.createDocument()
            mx.readFromXmlFile(doc, str(path))
            lib = mx.createDocument()
            mx.loadLibraries(mx.getDefaultDataLibraryFolders(), mx.getDefaultDataSearchPath(), lib)
            doc.setDataLibrary(lib)
            ok, msg = doc.validate()
            assert ok, msg
        elif target == "usd":
            from pxr import Usd, UsdShade

            stage = Usd.Stage.Open(str(path))
            ids = [
                UsdShade.Shader(p).GetIdAttr().Get()
                for p in stage.Traverse()
                if p.IsA(UsdShade.Shader)
            ]
            assert "UsdPreviewSurface" in ids, ids
        elif target == "mitsuba-native":
            env = {"PATH": "/usr/bin:/bin", "HOME": tempfile.gettempdir()}
            out = subprocess.run(
                [sys.executable, "-c", PLAIN_MITSUBA, str(path)],
                capture_output=True, text=True, env=env, timeout=600, check=False,
            )  # fmt: skip
            assert out.returncode == 0, out.stderr.strip().splitlines()[-1:]
            assert float(out.stdout) > 0.0, "black image"
        else:
            return "not checked"
    except Exception as exc:  # the report says which library refused what
        return f"FAILED: {textwrap.shorten(str(exc), 120)}"
    return "ok"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--film", default="one-to-one", help="gonio export --film: one-to-one, fitted")
    args = ap.parse_args()
    print(f"allocator: {steady_allocator()}")  # no timing pays page faults others do not
    names = NBRDF[:2] if args.quick else NBRDF
    rows, bad = [], 0
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        materials = [load_material(f"nbrdf:{n}") for n in names] + [measured_fit(folder)]
        materials += thin_film_materials()
        print(f"{'material':26s} {'target':15s} {'M2':>9s} {'src M2':>9s} {'dE00 max':>9s} "
              f"{'at':8s} check")  # fmt: skip
        for m in materials:
            out = folder / m.name
            out.mkdir()
            t0 = time.perf_counter()
            results = export_all(m, out, scene={"size": 32, "spp": 8}, film=args.film)
            seconds = time.perf_counter() - t0
            for r in results:
                row = r.row()
                status = check_file(r.target.name, r.path)
                bad += status.startswith("FAILED")
                print(
                    f"{m.name:26s} {r.target.name:15s} {row['M2']:9.4g} "
                    f"{row['source_M2']:9.4g} {row['dE00_max']:9.2f} "
                    f"{row['dE00_worst_geometry']:8s} {status}"
                )
                if "film" in row["cannot_hold"]:  # a thin film: written or left out, and why
                    print(f"{'':26s} {row['cannot_hold'][-160:]}")
                row = {k: v for k, v in row.items() if k != "file"}
                rows.append({"material": m.name, "export_s": seconds, "check": status, **row})
    write_result("bench_export", {"benchmark": "export", "rows": rows})
    print(f"{bad} file(s) refused by their library")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
