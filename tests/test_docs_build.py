"""The documentation site (docs/) builds with Sphinx with warnings as errors.

Skipped unless the docs extra is installed (``pip install -e '.[docs]'``). The build runs on a copy
of docs/ in a temporary folder, so it neither writes the generated API pages into the checkout
nor races with another build there.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("sphinx")
pytest.importorskip("numpydoc")
pytest.importorskip("myst_parser")

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"


def test_docs_build_without_warnings(tmp_path):
    src = tmp_path / "docs"
    shutil.copytree(DOCS, src, ignore=shutil.ignore_patterns("api", "_build", "__pycache__"))
    out = tmp_path / "html"
    env = {**os.environ, "DUALMOTOR_ROOT": str(ROOT)}
    env.pop("DUALMOTOR_DOCS_STRICT", None)
    proc = subprocess.run(
        [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-b", "html", "-q", str(src), str(out)],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-4000:]
    assert proc.stderr.strip() == "", proc.stderr[-4000:]
    for page in ("index", "own_car", "DESIGN", "api/index"):
        assert (out / f"{page}.html").is_file(), page
    for package in ("formulations", "solvers", "studies"):
        assert (out / "api" / f"{package}.html").is_file(), package
