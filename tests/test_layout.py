"""The package layout of docs/ARCHITECTURE.md holds: every module sits on a floor, imports
flow one way (down the floors, or along one), and no file grows past the size limit."""

from __future__ import annotations

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "src" / "gonio"
MAX_LINES = 600  # the standard's limit (files under ~600 lines), and the hard stop
#: files allowed past MAX_LINES for now, with the reason; each must still be past it
OVERSIZE: dict[str, str] = {}


def floors() -> dict[str, int]:
    """Top-level module or package name -> floor, read from ARCHITECTURE.md's floor table."""
    text = (ROOT / "docs" / "ARCHITECTURE.md").read_text(encoding="utf-8")
    block = text.split("```", 2)[1]
    out: dict[str, int] = {}
    floor = -1
    for line in block.splitlines():
        head = re.match(r"floor (\d+)\s", line)
        if head:
            floor = int(head[1])
        elif not line.startswith(" "):
            continue
        outside = re.sub(r"\([^()]*(\([^()]*\)[^()]*)*\)", " ", line)  # drop the (comments)
        for name, _ in re.findall(r"\b([a-z_]+)(\.py|/)", outside):
            out[name] = floor
    return out


def top_name(module: Path) -> str:
    parts = module.relative_to(PACKAGE).parts
    return parts[0].removesuffix(".py")


def imported(module: Path) -> set[str]:
    """Top-level gonio names ``module`` imports, at module level or inside functions."""
    tree = ast.parse(module.read_text(encoding="utf-8"))
    package = module.relative_to(PACKAGE).parent.parts
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = list(package[: len(package) - node.level + 1])
                target = base + (node.module.split(".") if node.module else [])
                if not target:  # "from .. import x" at the top: x is the module
                    target = [a.name for a in node.names]
                    names.update(target)
                    continue
                names.add(target[0])
            elif node.module and node.module.split(".")[0] == "gonio":
                parts = node.module.split(".")
                names.update([parts[1]] if len(parts) > 1 else [a.name for a in node.names])
        elif isinstance(node, ast.Import):
            for a in node.names:
                parts = a.name.split(".")
                if parts[0] == "gonio" and len(parts) > 1:
                    names.add(parts[1])
    return names


def modules() -> list[Path]:
    return sorted(
        p for p in PACKAGE.rglob("*.py") if p.name != "__init__.py" or p.parent != PACKAGE
    )


def test_every_module_is_on_a_floor() -> None:
    known = floors()
    missing = sorted({top_name(m) for m in modules()} - set(known) - {"__main__"})
    assert not missing, f"not on a floor of docs/ARCHITECTURE.md: {missing}"


def test_imports_flow_down_the_floors() -> None:
    known = floors()
    upward = []
    for m in modules():
        mine = top_name(m)
        if mine not in known:
            continue
        for other in imported(m) - {mine, "__version__"}:
            if other in known and known[other] > known[mine]:
                upward.append(
                    f"{m.relative_to(PACKAGE)} (floor {known[mine]}) imports {other} "
                    f"(floor {known[other]})"
                )
    assert not upward, "\n".join(upward)


def test_floor_table_reads_as_documented() -> None:
    known = floors()
    assert known["errors"] == 0 and known["samples"] == 1 and known["fit"] == 3
    assert known["report"] == known["measure"] == 4 and known["cli"] == 6


def test_no_file_past_the_size_limit() -> None:
    long = {
        str(m.relative_to(PACKAGE)): n
        for m in modules()
        if (n := len(m.read_text(encoding="utf-8").splitlines())) > MAX_LINES
    }
    assert set(long) == set(OVERSIZE), {k: n for k, n in long.items() if k not in OVERSIZE}


def test_relative_imports_resolve() -> None:
    html = imported(PACKAGE / "report" / "html.py")
    assert {"atomic", "errors", "material", "samples", "report"} <= html
    assert "render" in html  # a lazy import inside a function counts too
    assert "study" in imported(PACKAGE / "cli" / "study.py")
