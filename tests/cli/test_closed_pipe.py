"""A closed stdout (``gonio fit ... | head -1``, a pager quit early) must not cost the command
its files: the fit reported ``-> m.json`` and then rolled it back on BrokenPipeError."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from gonio.material import Material, load_material, sample_material


def test_fit_writes_its_material_when_stdout_is_closed(tmp_path: Path) -> None:
    sample_material(load_material("nbrdf:gold-metallic-paint"), step=2.0).write(tmp_path / "t.csv")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    args = [sys.executable, "-m", "gonio.cli.main", "fit", "t.csv", "--population", "8",
            "--max-generations", "3", "-o", "m.json"]  # fmt: skip
    proc = subprocess.Popen(
        args, cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE
    )
    assert proc.stdout is not None
    proc.stdout.close()  # the reader is gone before anything is printed
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err.decode()[-2000:]
    assert "Traceback" not in err.decode() and "BrokenPipe" not in err.decode()
    assert isinstance(load_material(tmp_path / "m.json"), Material)
