"""GLSL of the analytic models for Disney's BRDF Explorer, and a GLSL-subset evaluator.

BRDF Explorer needs the formula in GLSL, so here (and only here) the models are written a
second time, in another language. To keep the two from drifting, :func:`evaluate_glsl`
evaluates the generated shader with numpy and the tests compare it to
:meth:`gonio.models.base.Model.evaluate` on random directions.

Like :class:`gonio.models.base.Geometry`, the shaders never form ``1 - n.h`` (or
``1 - (n.h)^2``) by cancellation: ``sin^2 h = (h.X)^2 + (h.Y)^2`` and
``1 - n.h = sin^2 h / (1 + n.h)``, so sharp lobes are smooth in float32 near the peak instead
of quantised (``tests/render/test_glsl_cxx.py``: ABC ``B = 8e6``, the sharpest MERL fit, within
1 % of the float64 model; the cancelling form was 47 % off).

The generated shaders use a small subset of GLSL: top-level ``const float`` and functions
whose bodies are ``float|vec3 name = expr;`` declarations and one ``return expr;``; expressions
use ``+ - * /``, unary minus, calls, ``.x/.y/.z`` and numbers. The evaluator rejects anything
else, so what it evaluates is exactly what BRDF Explorer compiles.
"""

from __future__ import annotations

import ast
import re
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from ..errors import GonioError

__all__ = ["SHADERS", "brdf_explorer_file", "brdf_function", "evaluate_glsl", "shader_source"]

_COMMON = """\
const float PI = 3.14159265358979;

float fresnel_eq6(float c, float eta)
{
    float g = sqrt(max(eta * eta + c * c - 1.0, 0.0));
    float gpc = g + c;
    float gmc = g - c;
    float a = (gmc * gmc) / max(2.0 * gpc * gpc, 1e-12);
    float num = c * gpc - 1.0;
    float den = c * gmc + 1.0;
    return a * (1.0 + (num * num) / max(den * den, 1e-12));
}

float atten_eq5(float nh, float nv, float nl, float vh)
{
    float inv = 2.0 * nh / max(vh, 1e-12);
    return min(1.0, min(inv * nv, inv * nl));
}
"""

_FRAME = """\
    vec3 H = normalize(L + V);
    float nl = dot(N, L);
    float nv = dot(N, V);
    float nh = clamp(dot(N, H), 0.0, 1.0);
    float hx = dot(H, X);
    float hy = dot(H, Y);
    float sin2h = min(hx * hx + hy * hy, 1.0);
    float omnh = sin2h / (1.0 + nh);
    float vh = clamp(dot(V, H), 0.0, 1.0);
    float upper = step(1e-30, nl) * step(1e-30, nv);
"""

SHADERS: dict[str, str] = {
    "abc": """\
    float S = 1.0 / pow(1.0 + B * omnh, C);
    float spec = S * fresnel_eq6(vh, eta) * atten_eq5(nh, nv, nl, vh) / (PI * max(nl * nv, 1e-12));
    return upper * (vec3(kd_r, kd_g, kd_b) / PI + vec3(A_r, A_g, A_b) * spec);
""",
    "lafortune": """\
    float base = C_xy * (dot(L, X) * dot(V, X) + dot(L, Y) * dot(V, Y)) + C_z * nl * nv;
    float scale = max(max(abs(C_xy), abs(C_z)), 1e-12);
    float ratio = max(base, 0.0) / scale;
    float lobe = step(1e-30, ratio) * (alpha + 2.0) / (2.0 * PI) * pow(max(ratio, 1e-30), alpha);
    return upper * (vec3(rho_d_r, rho_d_g, rho_d_b) / PI + vec3(rho_s_r, rho_s_g, rho_s_b) * lobe);
""",
    "cook_torrance": """\
    float c2 = max(nh * nh, 1e-12);
    float D = exp(-sin2h / c2 / (m * m)) / (PI * m * m * c2 * c2);
    float spec = D * fresnel_eq6(vh, eta) * atten_eq5(nh, nv, nl, vh) / (4.0 * max(nl * nv, 1e-12));
    return upper * (vec3(kd_r, kd_g, kd_b) / PI + vec3(ks_r, ks_g, ks_b) * spec);
""",
    "cook_torrance_cf": """\
    float c2 = max(nh * nh, 1e-12);
    float D = exp(-sin2h / c2 / (m * m)) / (PI * m * m * c2 * c2);
    float spec = D * atten_eq5(nh, nv, nl, vh) / (4.0 * max(nl * nv, 1e-12));
    return upper * (vec3(kd_r, kd_g, kd_b) / PI + vec3(ks_r, ks_g, ks_b) * spec);
""",
    "ward": """\
    float c2 = max(nh * nh, 1e-12);
    float tan2 = sin2h / c2;
    float a2 = alpha * alpha;
    float lobe = exp(-tan2 / a2) / (4.0 * PI * a2 * sqrt(max(nl * nv, 1e-12)));
    return upper * (vec3(rho_d_r, rho_d_g, rho_d_b) / PI + vec3(rho_s_r, rho_s_g, rho_s_b) * lobe);
""",
    "ggx": """\
    float a2 = alpha * alpha;
    float t = nh * nh * a2 + sin2h;
    float D = a2 / (PI * max(t * t, 1e-12));
    float cl = max(nl * nl, 1e-12);
    float cv = max(nv * nv, 1e-12);
    float lam_l = 0.5 * (sqrt(1.0 + a2 * max(1.0 - cl, 0.0) / cl) - 1.0);
    float lam_v = 0.5 * (sqrt(1.0 + a2 * max(1.0 - cv, 0.0) / cv) - 1.0);
    float G2 = 1.0 / (1.0 + lam_l + lam_v);
    float spec = D * fresnel_eq6(vh, eta) * G2 / (4.0 * max(nl * nv, 1e-12));
    return upper * (vec3(kd_r, kd_g, kd_b) / PI + vec3(ks_r, ks_g, ks_b) * spec);
""",
}


_DECLARATION = re.compile(r"^\s*(?:float|vec3) (\w+) = ")
_SCALED_LOBE = re.compile(r"vec3\((\w+)_r, \1_g, \1_b\) \* (\w+)\)")


def per_channel_shader(body: str, shape: tuple[str, ...]) -> str:
    """The GLSL body of a per-channel-lobe model (Eq. PC.1) from its base model's ``body``:
    the base declarations once per channel, every local and every ``shape`` parameter renamed
    ``name_r`` / ``_g`` / ``_b``, and the base's ``vec3(s_r, s_g, s_b) * lobe`` made
    ``vec3(s_r * lobe_r, s_g * lobe_g, s_b * lobe_b)``: the base's GLSL, not a second copy."""
    lines = body.rstrip("\n").split("\n")
    *declarations, ret = lines
    names = {m.group(1) for ln in declarations if (m := _DECLARATION.match(ln))} | set(shape)
    renamed = re.compile(r"\b(" + "|".join(sorted(names, key=len, reverse=True)) + r")\b")
    out = [renamed.sub(rf"\1_{c}", ln) for c in "rgb" for ln in declarations]
    scaled = _SCALED_LOBE.search(ret)
    if scaled is None or scaled.group(2) not in names:
        raise GonioError(f"GLSL: no per-channel form of the return line {ret.strip()!r}")
    s, lobe = scaled.groups()
    per = ", ".join(f"{s}_{c} * {lobe}_{c}" for c in "rgb")
    out.append(ret[: scaled.start()] + f"vec3({per}))" + ret[scaled.end() :])
    return "\n".join(out) + "\n"


def _per_channel_shaders() -> dict[str, str]:
    """GLSL of every registered per-channel-lobe model whose base model has one."""
    from ..models import MODELS

    return {
        name: per_channel_shader(SHADERS[m.base_model.name], m.per_channel_shape)
        for name, m in MODELS.items()
        if getattr(m, "per_channel_shape", None) and m.base_model.name in SHADERS
    }


SHADERS.update(_per_channel_shaders())


def shader_source(model_name: str) -> str:
    """GLSL of ``vec3 BRDF(vec3 L, vec3 V, vec3 N, vec3 X, vec3 Y)`` (fr in 1/sr)."""
    if model_name not in SHADERS:
        raise GonioError(
            f"BRDF Explorer export: no GLSL for model {model_name!r} "
            f"(analytic models: {', '.join(sorted(SHADERS))})"
        )
    return brdf_function(SHADERS[model_name])


def brdf_function(body: str) -> str:
    """The common functions and ``vec3 BRDF(L, V, N, X, Y)`` around a model's ``body``."""
    return (
        _COMMON + "\nvec3 BRDF(vec3 L, vec3 V, vec3 N, vec3 X, vec3 Y)\n{\n" + _FRAME + body + "}\n"
    )


def converted_shader(source: str, matrix: Any) -> str:
    """``source``'s ``BRDF`` renamed ``gonio_fr`` and a ``BRDF`` that returns ``matrix @ fr``
    (Eq. EX.1's 3×3: a camera-RGB or XYZ material's fr in linear sRGB)."""
    if source.count("vec3 BRDF(") != 1:
        raise GonioError("GLSL: the shader must define BRDF once")
    c = [[repr(float(v)) for v in row] for row in np.asarray(matrix, dtype=np.float64)]
    rows = ", ".join(f"{r[0]} * f.x + {r[1]} * f.y + {r[2]} * f.z" for r in c)
    return (
        source.replace("vec3 BRDF(", "vec3 gonio_fr(")
        + "\nvec3 BRDF(vec3 L, vec3 V, vec3 N, vec3 X, vec3 Y)\n{\n"
        + "    vec3 f = gonio_fr(L, V, N, X, Y);\n"
        + f"    return vec3({rows});\n}}\n"
    )


def brdf_explorer_file(
    model: Any, values: Mapping[str, float], comment: str = "", to_srgb: Any = None
) -> str:
    """A BRDF Explorer ``.brdf`` file: flat parameters as sliders, defaults = ``values``;
    ``to_srgb``: Eq. EX.1's 3×3 applied to fr (:func:`converted_shader`)."""
    lines = ["analytic", ""]
    lines += [f"# {c}" for c in comment.splitlines() if c.strip()]
    lines.append("::begin parameters")
    for name, p in zip(model.flat_names(), model.flat_parameters(), strict=True):
        v = float(values[name])
        lo, hi = min(p.lower, v), max(p.upper, v)
        lines.append(f"float {name} {lo!r} {hi!r} {v!r}")
    lines.append("::end parameters")
    lines.append("")
    lines.append("::begin shader")
    source = shader_source(model.name)
    if to_srgb is not None:
        source = converted_shader(source, to_srgb)
    lines.append(source.rstrip("\n"))
    lines.append("::end shader")
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------ GLSL-subset evaluator
class Vec3:
    """numpy-backed GLSL ``vec3`` (component arrays broadcast)."""

    __array_ufunc__ = None  # ``ndarray * Vec3`` defers to ``Vec3.__rmul__``

    def __init__(self, x: Any, y: Any, z: Any) -> None:
        self.x, self.y, self.z = (np.asarray(c, dtype=np.float64) for c in (x, y, z))

    def _op(self, other: Any, f: Callable[[Any, Any], Any]) -> Vec3:
        if isinstance(other, Vec3):
            return Vec3(f(self.x, other.x), f(self.y, other.y), f(self.z, other.z))
        return Vec3(f(self.x, other), f(self.y, other), f(self.z, other))

    def _rop(self, other: Any, f: Callable[[Any, Any], Any]) -> Vec3:
        return Vec3(f(other, self.x), f(other, self.y), f(other, self.z))

    def __add__(self, o: Any) -> Vec3:
        return self._op(o, np.add)

    def __radd__(self, o: Any) -> Vec3:
        return self._rop(o, np.add)

    def __sub__(self, o: Any) -> Vec3:
        return self._op(o, np.subtract)

    def __rsub__(self, o: Any) -> Vec3:
        return self._rop(o, np.subtract)

    def __mul__(self, o: Any) -> Vec3:
        return self._op(o, np.multiply)

    def __rmul__(self, o: Any) -> Vec3:
        return self._rop(o, np.multiply)

    def __truediv__(self, o: Any) -> Vec3:
        return self._op(o, np.divide)

    def __neg__(self) -> Vec3:
        return Vec3(-self.x, -self.y, -self.z)


def _dot(a: Vec3, b: Vec3) -> Any:
    return a.x * b.x + a.y * b.y + a.z * b.z


def _normalize(a: Vec3) -> Vec3:
    return a / np.sqrt(_dot(a, a))


_BUILTINS: dict[str, Any] = {
    "vec3": Vec3,
    "dot": _dot,
    "normalize": _normalize,
    "max": np.maximum,
    "min": np.minimum,
    "clamp": lambda x, lo, hi: np.minimum(np.maximum(x, lo), hi),
    "pow": np.power,
    "exp": np.exp,
    "log": np.log,
    "sqrt": np.sqrt,
    "abs": np.abs,
    "step": lambda edge, x: np.where(np.asarray(x) < edge, 0.0, 1.0),
}
_TYPES = ("float", "vec3")
_FUNC = re.compile(r"^(float|vec3)\s+(\w+)\s*\(([^)]*)\)\s*$")
_DECL = re.compile(r"^(float|vec3)\s+(\w+)\s*=\s*(.+);$")
_CONST = re.compile(r"^const\s+float\s+(\w+)\s*=\s*(.+);$")
_RETURN = re.compile(r"^return\s+(.+);$")
_ALLOWED = (
    ast.Expression, ast.BinOp, ast.UnaryOp, ast.Call, ast.Name, ast.Load, ast.Constant,
    ast.Attribute, ast.Add, ast.Sub, ast.Mult, ast.Div, ast.USub,
)  # fmt: skip


def _compile(expr: str, known: set[str], where: str) -> Any:
    """Check that ``expr`` is in the GLSL subset and compile it."""
    if "**" in expr or "//" in expr or "%" in expr:
        raise GonioError(f"GLSL {where}: operator outside the subset in {expr!r}")
    tree = ast.parse(expr, mode="eval")
    for node in ast.walk(tree):
        if not isinstance(node, _ALLOWED):
            raise GonioError(f"GLSL {where}: {type(node).__name__} is outside the subset")
        if isinstance(node, ast.Constant) and type(node.value) is not float:
            raise GonioError(f"GLSL {where}: constant {node.value!r} is not a float literal")
        if isinstance(node, ast.Attribute) and node.attr not in ("x", "y", "z"):
            raise GonioError(f"GLSL {where}: member .{node.attr}")
        if isinstance(node, ast.Name) and node.id not in known:
            raise GonioError(f"GLSL {where}: {node.id!r} is not declared")
    return compile(tree, where, "eval")


def _parse(source: str, uniforms: set[str]) -> dict[str, Any]:
    """Parse the subset into Python callables (namespace name -> value or function)."""
    ns: dict[str, Any] = dict(_BUILTINS)
    lines = [ln.strip() for ln in source.splitlines()]
    lines = [ln for ln in lines if ln and not ln.startswith("//")]
    k = 0
    while k < len(lines):
        ln = lines[k]
        if m := _CONST.match(ln):
            ns[m[1]] = float(eval(_compile(m[2], set(ns) | uniforms, m[1]), {}, ns))
            k += 1
            continue
        m = _FUNC.match(ln)
        if not m or k + 1 >= len(lines) or lines[k + 1] != "{":
            raise GonioError(f"GLSL: cannot parse line {ln!r}")
        fname = m[2]
        args = [a.split() for a in m[3].split(",") if a.strip()]
        if any(len(a) != 2 or a[0] not in _TYPES for a in args):
            raise GonioError(f"GLSL: bad argument list of {fname}: {m[3]!r}")
        names = [a[1] for a in args]
        body: list[tuple[str | None, Any]] = []
        known = set(ns) | uniforms | set(names) | {fname}
        k += 2
        while lines[k] != "}":
            if d := _DECL.match(lines[k]):
                body.append((d[2], _compile(d[3], known, f"{fname}:{d[2]}")))
                known.add(d[2])
            elif r := _RETURN.match(lines[k]):
                body.append((None, _compile(r[1], known, f"{fname}:return")))
            else:
                raise GonioError(f"GLSL {fname}: cannot parse {lines[k]!r}")
            k += 1
        k += 1
        if not body or body[-1][0] is not None:
            raise GonioError(f"GLSL {fname}: must end with a return")
        ns[fname] = _function(names, body, ns)
    return ns


def _function(names: list[str], body: list[tuple[str | None, Any]], ns: dict[str, Any]) -> Any:
    def call(*args: Any) -> Any:
        local = dict(zip(names, args, strict=True))
        for target, code in body:
            value = eval(code, ns, local)
            if target is None:
                return value
            local[target] = value
        return None  # pragma: no cover - parser guarantees a final return

    return call


def evaluate_glsl(
    source: str, uniforms: Mapping[str, float], wi: np.ndarray, wo: np.ndarray
) -> np.ndarray:
    """Evaluate ``BRDF(L=wi, V=wo, N=z, X=x, Y=y)`` of a shader on ``(n, 3)`` -> ``(n, 3)``."""
    ns = _parse(source, set(uniforms))
    ns.update({k: float(v) for k, v in uniforms.items()})
    if "BRDF" not in ns:
        raise GonioError("GLSL: no BRDF function")
    n = len(wi)
    ex, ey, ez = (Vec3(*np.broadcast_to(np.eye(3)[i][:, None], (3, n))) for i in range(3))
    out = ns["BRDF"](Vec3(*wi.T), Vec3(*wo.T), ez, ex, ey)
    return np.stack(np.broadcast_arrays(out.x, out.y, out.z), axis=-1)
