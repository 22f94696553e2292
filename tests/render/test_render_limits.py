"""A render beyond the work limit is refused before it starts; passes bound its memory."""

from __future__ import annotations

from pathlib import Path

import pytest
from typer.testing import CliRunner

from gonio.cli.main import app
from gonio.render import images
from gonio.render.images import _spp_chunks, render_materials

from .conftest import material

runner = CliRunner()


@pytest.mark.parametrize(("size", "spp"), [(4096, 65536), (2048, 1025)])
def test_a_render_over_the_sample_limit_is_refused_in_one_line(
    tmp_path: Path, size: int, spp: int
) -> None:
    src = material("abc").save(tmp_path / "abc.json")
    out = tmp_path / "big.png"
    res = runner.invoke(app, ["render", str(src), "-o", str(out), "--size", str(size),
                              "--spp", str(spp)])  # fmt: skip
    assert res.exit_code == 2, res.output
    assert "samples per tile exceed the limit" in res.output
    assert "GONIO_MAX_RENDER_SAMPLES" in res.output and "Traceback" not in res.output
    assert not out.exists()


def test_the_limit_can_be_raised(monkeypatch: pytest.MonkeyPatch) -> None:
    from gonio.limits import check_render

    with pytest.raises(Exception, match="exceed the limit"):
        check_render(2048, 1025)
    monkeypatch.setenv("GONIO_MAX_RENDER_SAMPLES", str(2**33))
    check_render(2048, 1025)  # no error


@pytest.mark.parametrize(
    ("spp", "pixels"),
    [(64, 512**2), (1024, 512**2), (1025, 2048**2), (65536, 4096**2), (3000, 64**2), (7, 1)],
)
def test_passes_are_powers_of_two_within_the_lane_bound(spp: int, pixels: int) -> None:
    chunks = _spp_chunks(spp, pixels)
    assert sum(chunks) == spp and chunks == sorted(chunks, reverse=True)
    assert all(n & (n - 1) == 0 and n <= 1024 for n in chunks)
    assert all(n * pixels <= images.PASS_LANES for n in chunks)


def test_render_runs_its_passes_within_the_bound(monkeypatch: pytest.MonkeyPatch) -> None:
    """The bound applies to what Mitsuba is asked to render (a lowered bound, small tile)."""
    monkeypatch.setattr(images, "PASS_LANES", 32 * 32 * 4)  # 4 spp per pass at 32 x 32
    mi = images.use_mitsuba()
    asked: list[int] = []
    real = mi.render

    def spy(scene, *args, spp: int = 0, **kwargs):
        asked.append(spp)
        return real(scene, *args, spp=spp, **kwargs)

    monkeypatch.setattr(mi, "render", spy)
    render_materials([material("abc")], spp=16, size=32)
    assert asked == [4, 4, 4, 4]
