"""Variant choice: llvm_ad_rgb when LLVM works, scalar_rgb otherwise (said once)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

from gonio.backend import has_llvm
from gonio.render.variant import chosen_variant

from .conftest import PARAMS

SCRIPT = textwrap.dedent(
    """
    import numpy as np
    from gonio.material import Material
    from gonio.models import get_model
    from gonio.render.images import render_materials
    from gonio.render.plugins import ensure_plugins, mitsuba_bsdf_dict

    m = Material(get_model("ggx"), {"kd": [0.2, 0.3, 0.4], "ks": [1, 1, 1], "alpha": 0.3,
                                     "eta": 1.5})
    mi = ensure_plugins()
    mi2 = ensure_plugins()
    assert mi.variant() == "scalar_rgb", mi.variant()
    b = mi.load_dict(mitsuba_bsdf_dict(m))
    si = mi.SurfaceInteraction3f()
    cam, light = np.array([0.3, 0.1, 0.9**0.5]), np.array([-0.2, 0.0, 0.96**0.5])
    si.wi = mi.Vector3f(*cam)
    got = np.array(b.eval(mi.BSDFContext(), si, mi.Vector3f(*light)))
    ref = m.evaluate(light[None], cam[None])[0] * light[2]
    assert np.allclose(got, ref, rtol=1e-4), (got, ref)
    img = render_materials([m], spp=1, size=16).images[0]
    assert img.shape == (16, 16, 3) and img.mean() > 0
    print("OK")
    """
)


def test_chosen_variant_follows_llvm() -> None:
    if not os.environ.get("GONIO_MITSUBA_VARIANT"):
        assert chosen_variant() == ("llvm_ad_rgb" if has_llvm() else "scalar_rgb")


def test_scalar_fallback_works_and_says_so_once() -> None:
    env = {**os.environ, "GONIO_NO_LLVM": "1"}
    env.pop("GONIO_MITSUBA_VARIANT", None)
    res = subprocess.run(
        [sys.executable, "-c", SCRIPT], env=env, capture_output=True, text=True, timeout=120
    )
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "OK"
    assert res.stderr.count("scalar_rgb") == 1


EVERY_MODEL = textwrap.dedent(
    """
    import json, sys
    import numpy as np
    from gonio.material import Material
    from gonio.models import get_model
    from gonio.render.plugins import ensure_plugins, mitsuba_bsdf_dict

    mi = ensure_plugins()
    assert mi.variant() == "scalar_rgb", mi.variant()
    rng = np.random.default_rng(4)
    for name, params in json.loads(sys.argv[1]).items():
        m = Material(get_model(name), params)
        b = mi.load_dict(mitsuba_bsdf_dict(m))
        for _ in range(5):
            cam, light = (v / np.linalg.norm(v) for v in rng.uniform([-1, -1, 0.2], 1, (2, 3)))
            si = mi.SurfaceInteraction3f()
            si.wi = mi.Vector3f(*cam)
            got = np.array(b.eval(mi.BSDFContext(), si, mi.Vector3f(*light)))
            ref = m.evaluate(light[None], cam[None])[0] * light[2]
            assert np.allclose(got, ref, rtol=2e-4, atol=1e-6), (name, got, ref)
    print("OK")
    """
)


def test_every_model_evaluates_on_the_scalar_variant() -> None:
    """Without LLVM, Mitsuba's scalar_rgb runs the same plugins one direction at a time: every
    model equals its numpy evaluation there. The thin film with a spread failed (its series'
    loop handed numpy lanes to Dr.Jit's scalar calls: TypeError in maximum)."""
    env = {**os.environ, "GONIO_NO_LLVM": "1"}
    env.pop("GONIO_MITSUBA_VARIANT", None)
    args = [sys.executable, "-c", EVERY_MODEL, json.dumps(PARAMS)]
    res = subprocess.run(args, env=env, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
    assert res.stdout.strip() == "OK"
