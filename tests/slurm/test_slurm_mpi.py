"""LAMMPS across MPI ranks, locally and inside SLURM allocations, with the pip wheel's MPICH.

Measured on this machine (Debian SLURM 22.05, MPICH 5.0.2 from the ``mpich`` wheel):
- ``srun --mpi=pmi2 -n 2 lmp`` runs one 2-rank LAMMPS; plain ``srun -n 2`` (``MpiDefault=none``) starts two
  independent 1-rank copies; ``--mpi=pmix`` fails (Debian's SLURM cannot load PMIx).
- ``mpirun -n 2`` (hydra) also works inside an allocation: hydra starts its proxy through srun (step ``.0``).
``run_lammps(..., launcher="srun")`` therefore passes ``--mpi=pmi2`` and checks that LAMMPS ran on the ranks
asked for. The observables are those of the fixture fluid box (tests/slurm/fluid_box.lmp).
"""

import json
import math
import sys

import pytest
from slurm_helpers import FLUID_JOB, HERE, read_json, run, sacct_state, sbatch_wait

from rbcsed.core.errors import ParameterError
from rbcsed.lammps.run import launcher_command

FLUID_INPUT = HERE / "fluid_box.lmp"
OBSERVABLES = ("u_mode_um_per_us", "ke_pg_um2_per_us2", "rho_std_pg_per_um3")
MPI_RTOL = 1e-9
"""1 vs 2 ranks differ only by the summation order of pair forces across the sub-domain boundary (measured: u_mode
and ke equal to 13 digits, rho_std to 2e-12 relative after 500 steps of the fluid box)."""


def test_launcher_command_prefixes():
    assert launcher_command("mpirun", 1) == []
    assert launcher_command("mpirun", 2)[1:] == ["-n", "2"]
    assert launcher_command("srun", 2) == ["srun", "--mpi=pmi2", "-n", "2"]
    with pytest.raises(ParameterError, match="launcher"):
        launcher_command("aprun", 2)


def _fluid(tmp_path, name, *args):
    workdir = tmp_path / name
    run([sys.executable, str(FLUID_JOB), "run", "--workdir", str(workdir), "--out", str(workdir / "final.json"),
         *map(str, args)], timeout_s=300)
    return read_json(workdir / "final.json")


@pytest.mark.slurm
def test_one_and_two_ranks_agree_and_match_stokes(tmp_path):
    one = _fluid(tmp_path, "np1", "--np", 1)
    two = _fluid(tmp_path, "np2", "--np", 2)
    assert (one["np"], two["np"]) == (1, 2)
    for key in OBSERVABLES:
        assert two[key] == pytest.approx(one[key], rel=MPI_RTOL), key
    # Kolmogorov flow from rest (fluid_box.lmp header): U (1 - exp(-t/tau)) with U = n A L^2 / (4 pi^2 eta),
    # tau = rho0 L^2 / (4 pi^2 eta); A = 0.016 nN, L = 12 um, eta = 1.2 pg/(um us), t = 500 x 0.02 us.
    # Measured +5.6 % (Morris viscosity with a Lucy kernel h = 2.5 a over-resolves nothing at L = 12 a).
    k2 = (2 * math.pi / 12.0) ** 2
    u_stokes = 0.016 / (1.2 * k2) * (1 - math.exp(-10.0 * 1.2 * k2 / 1.0))
    assert one["u_mode_um_per_us"] == pytest.approx(u_stokes, rel=0.10)


def _in_allocation(tmp_path, launcher, env=""):
    """run_lammps on 2 ranks inside a 2-task sbatch allocation; returns (job id, job output, result dict)."""
    script = f"""{env}
{sys.executable} - <<'PY'
import json
from rbcsed.core.errors import SimulationFailed
from rbcsed.lammps.run import run_lammps
try:
    r = run_lammps("{FLUID_INPUT}", "run", np=2, launcher="{launcher}", variables={{"steps": 200}}, timeout_s=240)
    out = {{"ok": True, "procs": r.timing.get("procs"), "log": r.log_text()[-4000:]}}
except SimulationFailed as exc:
    out = {{"ok": False, "cause": exc.cause, "message": str(exc)}}
open("result.json", "w").write(json.dumps(out))
PY
"""
    job_id, output = sbatch_wait(script, ntasks=2, workdir=tmp_path / launcher, timeout_s=300)
    result = json.loads((tmp_path / launcher / "result.json").read_text())
    return job_id, output, result


def _final_line(log):
    return [ln for ln in log.splitlines() if ln.startswith("FINAL")][-1]


@pytest.mark.slurm
@pytest.mark.parametrize("launcher", ["srun", "mpirun"])
def test_run_lammps_on_two_ranks_inside_an_allocation(cluster, tmp_path, launcher):
    job_id, output, result = _in_allocation(tmp_path, launcher)
    assert result["ok"], result
    assert result["procs"] == 2
    assert sacct_state(job_id) == ("COMPLETED", "0:0")
    local = run([sys.executable, str(FLUID_JOB), "run", "--workdir", str(tmp_path / "local"), "--out",
                 str(tmp_path / "local.json"), "--np", "2", "--steps", "200"], timeout_s=300)
    assert local.returncode == 0
    local_log = (tmp_path / "local" / "log.lammps").read_text()
    # same binary, same decomposition: the SLURM run is bit-identical to the local mpirun run
    assert _final_line(result["log"]) == _final_line(local_log)


@pytest.mark.slurm
def test_srun_without_a_pmi_plugin_is_caught(cluster, tmp_path):
    _, _, result = _in_allocation(tmp_path, "srun", env="export RBCSED_SRUN_MPI=none")
    assert not result["ok"]
    assert result["cause"] == "mpi_launch"
    assert "asked for 2 MPI ranks but LAMMPS ran on 1" in result["message"]
