"""Every benchmark script answers ``--help`` with its docstring, at once and without running anything.

A benchmark's command line is its interface (docs and closing notes quote it); one that ran the whole benchmark
on ``--help`` (as collapse_work_precision.py once did, ~30 s) or ignored unknown options would surprise a user.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

BENCHMARKS = sorted((Path(__file__).resolve().parents[1] / "benchmarks").glob("*.py"))


@pytest.mark.parametrize("script", BENCHMARKS, ids=lambda p: p.stem)
def test_benchmark_answers_help_with_its_docstring(script):
    first_line = ast.get_docstring(ast.parse(script.read_text())).splitlines()[0]
    out = subprocess.run([sys.executable, str(script), "--help"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith("usage:")
    assert first_line.split()[0] in out.stdout


@pytest.mark.parametrize("script", BENCHMARKS, ids=lambda p: p.stem)
def test_benchmark_refuses_an_unknown_option(script):
    out = subprocess.run([sys.executable, str(script), "--no-such-option"], capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 2  # argparse's usage error (a missing required option counts too)
    assert "error:" in out.stderr
