"""Material JSON round trip and validation."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from gonio.data import published_fit
from gonio.errors import MaterialError
from gonio.material import Material, load_material
from gonio.models import get_model

BMP = published_fit("abc", "blue-metallic-paint")


def test_round_trip(tmp_path: Path) -> None:
    m = Material(get_model("abc"), BMP, name="bmp", provenance={"seed": 3})
    back = load_material(m.save(tmp_path / "m.json"))
    assert back.params == m.params and back.name == "bmp"
    assert back.provenance["seed"] == 3 and "gonio_version" in back.provenance
    d = json.loads((tmp_path / "m.json").read_text())
    assert d["model"] == "abc" and d["convention"].startswith("lowetal2012")
    wi = np.array([[0.0, 0.0, 1.0]])
    np.testing.assert_array_equal(back.evaluate(wi, wi), m.evaluate(wi, wi))


def test_from_vector() -> None:
    model = get_model("abc")
    m = Material.from_vector(model, model.pack(BMP))
    assert m.params == model.validate(BMP)


@pytest.mark.parametrize(
    "content, message",
    [
        ("not json", "invalid JSON"),
        ('{"a": 1}', "not a gonio material"),
        ('{"gonio_material": 1, "model": "nope", "parameters": {}}', "unknown model"),
        ('{"gonio_material": 1, "model": "abc", "parameters": {"kd": 1}}', "missing"),
    ],
)
def test_bad_files(tmp_path: Path, content: str, message: str) -> None:
    p = tmp_path / "bad.json"
    p.write_text(content)
    with pytest.raises(MaterialError, match=message):
        load_material(p)


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(MaterialError, match="no such material file"):
        load_material(tmp_path / "x.json")


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (
            {"channels": "cmyk"},
            "m.json: channels 'cmyk' is not one of camera_rgb, srgb_linear, xyz, model_rgb$",
        ),
        (
            {"gonio_material": 99},
            r"m.json: gonio_material format 99 is newer than this gonio reads \(1\); upgrade gonio",
        ),
        ({"gonio_material": "1"}, "m.json: gonio_material '1' is not a format version"),
        ({"gonio_material": True}, "m.json: gonio_material True is not a format version"),
        ({"gonio_material": 0}, "m.json: gonio_material format 0 does not exist"),
        ({"gonio_material": float("inf")}, "m.json: gonio_material inf is not a format version"),
        ({"gonio_material": float("nan")}, "m.json: gonio_material nan is not a format version"),
        ({"model": "nbrdf", "source": "gold-metallic-paint", "channels": "cmyk"}, "m.json: chan"),
    ],
)
def test_unknown_channels_or_a_newer_format_name_the_file(
    tmp_path: Path, edit: dict, message: str
) -> None:
    """``"channels": "cmyk"`` was refused without the file's name (or, before, read with a
    note); ``"gonio_material": 99`` was read as if it were format 1."""
    d = Material(get_model("abc"), BMP, name="bmp").to_dict()
    path = tmp_path / "m.json"
    path.write_text(json.dumps({**d, **edit}))
    with pytest.raises(MaterialError, match=message):
        load_material(path)
    with pytest.raises(MaterialError, match=r"^my file: "):
        Material.from_dict({**d, **edit}, "my file")
    assert load_material(Material(get_model("abc"), BMP).save(tmp_path / "ok.json")).params
