"""Shared test materials: one moderate parameter set per analytic model."""

from __future__ import annotations

from typing import Any

import pytest

from gonio.material import Material
from gonio.models import get_model

PARAMS: dict[str, dict[str, Any]] = {
    "abc": {"kd": [0.2, 0.3, 0.4], "A": [3.0, 2.0, 1.0], "B": 300.0, "C": 0.9, "eta": 1.5},
    "lafortune": {
        "rho_d": [0.2, 0.3, 0.4],
        "rho_s": [0.5, 0.4, 0.3],
        "C_xy": -0.9,
        "C_z": 1.0,
        "alpha": 30.0,
    },
    "cook_torrance": {"kd": [0.2, 0.3, 0.4], "ks": [0.8, 0.6, 0.4], "m": 0.25, "eta": 1.5},
    "cook_torrance_cf": {"kd": [0.2, 0.3, 0.4], "ks": [0.5, 0.4, 0.3], "m": 0.3},
    "ward": {"rho_d": [0.2, 0.3, 0.4], "rho_s": [0.3, 0.2, 0.1], "alpha": 0.2},
    "ggx": {"kd": [0.2, 0.3, 0.4], "ks": [1.0, 0.8, 0.6], "alpha": 0.3, "eta": 1.5},
    "abc_rgb": {
        "kd": [0.2, 0.3, 0.4],
        "A": [3.0, 2.0, 1.0],
        "B": [300.0, 200.0, 60.0],
        "C": [0.9, 1.1, 0.6],
        "eta": [1.4, 1.5, 2.0],
    },
    "ggx_rgb": {
        "kd": [0.2, 0.3, 0.4],
        "ks": [1.0, 0.8, 0.6],
        "alpha": [0.15, 0.3, 0.5],
        "eta": [1.4, 1.5, 2.0],
    },
    "thin_film": {
        "kd": [0.02, 0.02, 0.02],
        "ks": [1.0, 1.0, 1.0],
        "alpha": 0.3,
        "d": 350.0,
        "eta_film": 1.45,
        "eta": 1.2,
        "kappa": 3.0,
    },
    "abc_table": {
        **{f"kd{k}": [0.2, 0.3 - 0.02 * k, 0.1 + 0.03 * k] for k in range(8)},
        **{f"A{k}": [3.0 - 0.3 * k, 2.0, 0.5 + 0.2 * k] for k in range(8)},
        "B": 300.0,
        "C": 0.9,
        "eta": 1.5,
    },
    "ggx_table": {
        **{f"kd{k}": [0.2, 0.3 - 0.02 * k, 0.1 + 0.03 * k] for k in range(8)},
        **{f"ks{k}": [1.0 - 0.1 * k, 0.8, 0.3 + 0.1 * k] for k in range(8)},
        "alpha": 0.3,
        "eta": 1.5,
    },
}
PARAMS["thin_film_spread"] = {**PARAMS["thin_film"], "spread": 0.15}  # the film, +-15 % thick


# the tensor tables: their 1-D table's colours in every theta_h cell, the theta_h cells tinted
for _name, _suffix in [(n, s) for n in ("abc_table", "ggx_table") for s in ("2", "2f", "2c")]:
    _flat = get_model(_name + _suffix).from_base(
        {k: v for k, v in PARAMS[_name].items() if not k[-1].isdigit()}
        | {n: PARAMS[_name][f"{n}0"] for n in get_model(_name).table_names}
    )
    for _key in list(_flat):
        if "_" in _key and _key[0] in "kA":
            j = int(_key.rsplit("_", 1)[1])
            t = 0.5 * j / (len(get_model(_name + _suffix).h_knots) - 1)  # 0.1 j for 6 knots
            _flat[_key] = [v * (1.0 + t * (c - 1)) for c, v in enumerate(_flat[_key])]
    PARAMS[_name + _suffix] = _flat


def material(name: str) -> Material:
    return Material(get_model(name), PARAMS[name], name=f"test-{name}")


@pytest.fixture(params=sorted(PARAMS))
def any_material(request: pytest.FixtureRequest) -> Material:
    return material(request.param)
