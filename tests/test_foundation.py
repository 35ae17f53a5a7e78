"""The foundation: LAMMPS importable and runnable without exports, on 1 and 2 MPI ranks; error messages."""

import subprocess
import sys

import pytest

from rbcsed.core.errors import ParameterError, SimulationFailed, check_range
from rbcsed.lammps.env import import_lammps
from rbcsed.lammps.run import diagnose, run_lammps


def test_import_lammps_without_ld_library_path(monkeypatch):
    # A fresh interpreter with no LD_LIBRARY_PATH: rbcsed must make `import lammps` work by itself.
    code = (
        "from rbcsed.lammps.env import import_lammps\n"
        "lmp = import_lammps().lammps(cmdargs=['-log', 'none', '-screen', 'none'])\n"
        "print(lmp.version())\n"
    )
    env = {"PATH": "/usr/bin:/bin"}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    assert int(out.stdout.strip()) >= 20250722


def test_in_process_lammps_computes():
    lmp = import_lammps().lammps(cmdargs=["-log", "none", "-screen", "none"])
    lmp.commands_string("variable x equal 6*7")
    assert lmp.extract_variable("x") == 42.0
    lmp.close()


@pytest.mark.parametrize("np", [1, 2])
def test_run_lammps_serial_and_mpi(tmp_path, np):
    inp = tmp_path / "in.hello"
    inp.write_text("variable r equal 1\nprint \"ranks ${r}\"\nlattice sc 1.0\nregion b block 0 2 0 2 0 2\n"
                   "create_box 1 b\ncreate_atoms 1 box\nmass 1 1.0\nrun 0\n")
    res = run_lammps(inp, tmp_path, np=np)
    assert res.returncode == 0
    assert "8 atoms" in res.log_text()
    assert res.timing["procs"] == np


def test_failed_run_is_diagnosed(tmp_path):
    inp = tmp_path / "in.bad"
    inp.write_text("this_is_not_a_command\n")
    with pytest.raises(SimulationFailed) as exc:
        run_lammps(inp, tmp_path)
    assert "lammps_error" in str(exc.value) or "Unknown command" in str(exc.value)


def test_diagnose_lost_atoms():
    cause, msg = diagnose("ERROR: Lost atoms: original 100 current 98 (src/thermo.cpp:494)")
    assert cause == "lost_atoms" and "timestep" in msg


def test_parameter_error_names_value_and_range():
    with pytest.raises(ParameterError) as exc:
        check_range("hematocrit phi", 0.72, 0.0, 0.6, low_inclusive=False)
    text = str(exc.value)
    assert "hematocrit phi" in text and "0.72" in text and "<= 0.6" in text
    with pytest.raises(ParameterError, match="finite real number"):
        check_range("gamma", "abc", 0.0)
