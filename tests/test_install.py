"""The package works outside the checkout: its templates and reference data ship as package data, and library code
refuses (with a message naming the fix) instead of building the LAMMPS plugin itself."""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("wheel")
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--quiet",
                    "-w", str(out), str(ROOT)], check=True, capture_output=True, timeout=300)
    (whl,) = out.glob("rbcsed-*.whl")
    return whl


def test_wheel_holds_templates_reference_data_and_plugin_sources(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    templates = {p.relative_to(ROOT / "src").as_posix() for p in (ROOT / "src/rbcsed/lammps_inputs").rglob("*.j2")}
    data = {p.relative_to(ROOT / "src").as_posix() for p in (ROOT / "src/rbcsed/data").glob("*.csv")}
    assert templates and data
    assert templates <= names, sorted(templates - names)
    assert data <= names, sorted(data - names)
    assert "rbcsed/plugin/fix_rbc_bounceback.cpp" in names


def test_installed_wheel_renders_a_template_and_reads_reference_data(wheel, tmp_path):
    """Unpacked away from the checkout, the package finds its templates and tables through importlib."""
    zipfile.ZipFile(wheel).extractall(tmp_path / "site")
    code = ("import rbcsed, sys; from rbcsed.lammps.render import environment;"
            "from rbcsed.validation.stokes_flow import zick_homsy_table;"
            "assert str(tmp) in rbcsed.__file__, rbcsed.__file__;"
            "environment().get_template('scene.lmp.j2');"
            "print(len(zick_homsy_table()))").replace("tmp", repr(str(tmp_path / "site")))
    env = {"PYTHONPATH": str(tmp_path / "site"), "PATH": "/usr/bin:/bin"}
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    assert int(out.stdout) > 5


def test_missing_plugin_is_refused_with_the_fix_named(monkeypatch, tmp_path):
    from rbcsed.plugin import PluginNotBuilt, ensure_plugin

    monkeypatch.setenv("RBCSED_PLUGIN", str(tmp_path / "nowhere.so"))
    with pytest.raises(PluginNotBuilt, match="make setup"):
        ensure_plugin()
