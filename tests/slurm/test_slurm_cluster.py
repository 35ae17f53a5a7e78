"""The single-node test cluster itself: srun, sbatch, and job accounting that reports real job states.

Snakemake's SLURM executor plugin reads job states with ``sacct`` (it hangs when accounting is disabled), so these
tests check exactly what it relies on: COMPLETED / FAILED with the exit code / CANCELLED after ``scancel``.
"""

import os
import time

import pytest
from slurm_helpers import ACCOUNT, PARTITION, run, sacct_state, sbatch_wait

pytestmark = pytest.mark.slurm


def test_node_is_this_host_with_its_cores(cluster):
    out = run(["sinfo", "-h", "-N", "-o", "%N %c %T %P"]).stdout.split()
    node, cpus, state, partition = out[:4]
    assert node == os.uname().nodename.split(".")[0]
    assert int(cpus) == os.cpu_count()
    assert state in ("idle", "mixed", "allocated")
    assert partition.rstrip("*") == PARTITION


def test_srun_starts_one_task_per_requested_rank(cluster):
    out = run(["srun", "-p", PARTITION, "-A", ACCOUNT, "-n", "2", "bash", "-c", "echo task $SLURM_PROCID"]).stdout
    assert sorted(ln for ln in out.splitlines() if ln.startswith("task")) == ["task 0", "task 1"]


def test_sbatch_states_reach_accounting(cluster, tmp_path):
    ok_id, ok_out = sbatch_wait("echo done\n", workdir=tmp_path / "ok")
    bad_id, _ = sbatch_wait("exit 3\n", workdir=tmp_path / "bad")
    assert "done" in ok_out
    assert sacct_state(ok_id) == ("COMPLETED", "0:0")
    assert sacct_state(bad_id) == ("FAILED", "3:0")


def test_scancel_shows_as_cancelled(cluster, tmp_path):
    res = run(["sbatch", "--parsable", "-p", PARTITION, "-A", ACCOUNT, "-o", str(tmp_path / "sleep.out"),
               "--wrap", "sleep 120"])
    job_id = int(res.stdout.strip().split(";")[0])
    for _ in range(100):  # until it runs
        if run(["squeue", "-h", "-j", str(job_id), "-o", "%T"], check=False).stdout.strip() == "RUNNING":
            break
        time.sleep(0.2)
    run(["scancel", str(job_id)])
    state, _ = sacct_state(job_id)
    assert state == "CANCELLED"
