"""Helpers of the SLURM tests (``pytest -m slurm tests/slurm``, run by ``make test-slurm``).

They need the single-node test cluster of ``tests/slurm/start_cluster.sh``. Without it the tests skip, except when
``RBCSED_SLURM_REQUIRED=1`` (set by ``make test-slurm``), where a missing cluster is a failure.
"""

from __future__ import annotations

import csv
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
FIXTURE = HERE / "fixture"
FLUID_JOB = FIXTURE / "fluid_job.py"
VENV_BIN = Path(sys.executable).parent
PARTITION = os.environ.get("RBCSED_SLURM_PARTITION", "rbcsed")
ACCOUNT = os.environ.get("RBCSED_SLURM_ACCOUNT", "rbcsed")
SNAKEMAKE_TIMEOUT_S = 400
"""Hard limit for one Snakemake invocation: the SLURM plugin can hang forever when it cannot read job states."""


def slurm_env() -> dict:
    """Environment for clients and Snakemake: the venv first on PATH (jobs inherit it through sbatch)."""
    env = dict(os.environ)
    env["PATH"] = f"{VENV_BIN}{os.pathsep}{env.get('PATH', '')}"
    return env


def _cluster_problem() -> str | None:
    if shutil.which("sinfo") is None:
        return "SLURM clients are not installed (run tests/slurm/start_cluster.sh as root)"
    try:
        out = subprocess.run(["sinfo", "-h", "-o", "%T"], capture_output=True, text=True, timeout=20, env=slurm_env())
    except subprocess.TimeoutExpired:
        return "sinfo timed out: is slurmctld running?"
    states = out.stdout.split()
    if out.returncode != 0 or not states:
        return f"no SLURM controller answers (sinfo: {out.stderr.strip()[:200]}); run tests/slurm/start_cluster.sh"
    if not any(s in ("idle", "mixed", "allocated") for s in states):
        return f"the test node is not usable (state {states})"
    return None


@pytest.fixture(scope="session")
def cluster():
    """Skip (or fail under ``RBCSED_SLURM_REQUIRED=1``) unless the test cluster answers and its node is up."""
    problem = _cluster_problem()
    if problem:
        if os.environ.get("RBCSED_SLURM_REQUIRED") == "1":
            pytest.fail(f"needs the SLURM test cluster: {problem}")
        pytest.skip(f"needs the SLURM test cluster: {problem}")
    return {"partition": PARTITION, "account": ACCOUNT}


def run(cmd, *, cwd=None, timeout_s=120, check=True, env=None) -> subprocess.CompletedProcess:
    """Run a command with a timeout; on timeout kill its whole process group (it is our own child's group)."""
    proc = subprocess.Popen(cmd, cwd=cwd, env=env or slurm_env(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, start_new_session=True)
    try:
        out, _ = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        out, _ = proc.communicate()
        pytest.fail(f"{cmd[0]} did not finish in {timeout_s} s:\n{out[-3000:]}")
    result = subprocess.CompletedProcess(cmd, proc.returncode, out, "")
    if check and proc.returncode != 0:
        pytest.fail(f"{' '.join(map(str, cmd))} exited {proc.returncode}:\n{out[-3000:]}")
    return result


def sbatch_wait(script: str, *, ntasks=1, workdir: Path, timeout_s=180, extra=()) -> tuple[int, str]:
    """Submit ``script`` (bash) with ``sbatch --wait``; return (job id, job output)."""
    workdir.mkdir(parents=True, exist_ok=True)
    (workdir / "job.sh").write_text("#!/bin/bash\nset -euo pipefail\n" + script)
    res = run(["sbatch", "--parsable", "--wait", f"--ntasks={ntasks}", "-p", PARTITION, "-A", ACCOUNT,
               "-o", "job.out", *extra, "job.sh"], cwd=workdir, timeout_s=timeout_s, check=False)
    job_id = int(res.stdout.strip().splitlines()[0].split(";")[0])
    return job_id, (workdir / "job.out").read_text() if (workdir / "job.out").exists() else ""


def sacct_state(job_id: int, timeout_s=30) -> tuple[str, str]:
    """(State, ExitCode) of a job from accounting; waits for the record of a finished job to arrive."""
    end = time.monotonic() + timeout_s
    while True:
        out = run(["sacct", "-n", "-X", "-P", "-j", str(job_id), "-o", "State,ExitCode"], check=False).stdout
        line = out.strip().splitlines()[0] if out.strip() else ""
        state = line.split("|")[0].split()[0] if line else ""
        if state and state not in ("PENDING", "RUNNING", "COMPLETING") or time.monotonic() > end:
            return state, line.split("|")[1] if "|" in line else ""
        time.sleep(0.5)


def snakemake_fixture(workdir: Path, *, slurm: bool, config: dict | None = None, background=False, extra=()):
    """Run the fixture workflow (tests/slurm/fixture/Snakefile) locally or through the SLURM executor plugin."""
    cmd = [str(VENV_BIN / "snakemake"), "-s", str(FIXTURE / "Snakefile"), "--directory", str(workdir)]
    if slurm:
        cmd += ["--workflow-profile", str(FIXTURE / "profiles" / "slurm"),
                "--default-resources", f"slurm_partition={PARTITION}", f"slurm_account={ACCOUNT}",
                "mem_mb=500", "runtime=10"]
    else:
        cmd += ["--cores", "2"]
    cfg = {"launcher": "srun" if slurm else "mpirun", **(config or {})}
    cmd += ["--config", *[f"{k}={v}" for k, v in cfg.items()], *extra]
    if background:
        return subprocess.Popen(cmd, env=slurm_env(), stdout=open(workdir.parent / f"{workdir.name}.log", "w"),
                                stderr=subprocess.STDOUT, text=True, start_new_session=True)
    return run(cmd, timeout_s=SNAKEMAKE_TIMEOUT_S, check=False)


def slurm_job_ids(workdir: Path, rule: str) -> list[int]:
    """SLURM job ids the executor plugin submitted for ``rule`` (from its per-job log files, which sit in one
    folder per wildcard combination for rules with wildcards)."""
    logs = (workdir / ".snakemake" / "slurm_logs" / f"rule_{rule}").rglob("*.log")
    return sorted(int(p.stem) for p in logs if p.stem.isdigit())


def read_table(path: Path) -> list[dict]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def read_json(path: Path) -> dict:
    return json.loads(Path(path).read_text())


def kill_group(proc: subprocess.Popen) -> None:
    """End a background Snakemake we started (its own process group), if it is still running."""
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
