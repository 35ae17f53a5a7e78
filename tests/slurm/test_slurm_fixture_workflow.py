"""The cluster path with the fixture workflow (tests/slurm/fixture/Snakefile) through the SLURM executor plugin.

Proves, before the real scenes land: a 2-rank LAMMPS rule and a single-core rule run as SLURM jobs; the table equals
the local run's; ``scancel`` of the running LAMMPS job, then a second invocation, resumes from the last restart;
a blow-up is a FAILED job with its health message in the log and its downstream rule is never submitted.
"""

import sys
import time

import pytest
from slurm_helpers import (
    FLUID_JOB,
    kill_group,
    read_json,
    read_table,
    run,
    sacct_state,
    slurm_job_ids,
    snakemake_fixture,
)

pytestmark = pytest.mark.slurm

NUMERIC = ("u_mode_um_per_us", "ke_pg_um2_per_us2", "rho_std_pg_per_um3")


def test_slurm_table_equals_local_table(cluster, tmp_path):
    local = snakemake_fixture(tmp_path / "local", slurm=False)
    assert local.returncode == 0, local.stdout[-3000:]
    on_slurm = snakemake_fixture(tmp_path / "slurm", slurm=True)
    assert on_slurm.returncode == 0, on_slurm.stdout[-3000:]

    fluid_ids = slurm_job_ids(tmp_path / "slurm", "fluid")
    summary_ids = slurm_job_ids(tmp_path / "slurm", "summarize")
    assert len(fluid_ids) == 1 and len(summary_ids) == 1
    assert sacct_state(fluid_ids[0]) == ("COMPLETED", "0:0")
    assert sacct_state(summary_ids[0]) == ("COMPLETED", "0:0")
    alloc = run(["sacct", "-n", "-X", "-P", "-j", str(fluid_ids[0]), "-o", "NCPUS"]).stdout.split()
    assert alloc == ["2"]  # resources: tasks=2 became a 2-core allocation
    assert read_json(tmp_path / "slurm" / "results" / "fluid" / "final.json")["np"] == 2

    # both runs use 2 ranks with the same decomposition, so the tables are equal to the printed digits
    # (1 vs 2 ranks would differ by summation order only: < 1e-9 relative, test_slurm_mpi.py)
    assert read_table(tmp_path / "slurm" / "results" / "summary.csv") == read_table(
        tmp_path / "local" / "results" / "summary.csv")


def _wait_for(predicate, timeout_s, what):
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        value = predicate()
        if value:
            return value
        time.sleep(0.5)
    pytest.fail(f"timed out after {timeout_s} s waiting for {what}")


def test_scancel_then_resume_from_last_restart(cluster, tmp_path):
    steps, every = 2000, 100  # fluid_job.py writes a restart every 100 steps
    config = {"steps": steps, "L_um": 10}  # ~1 ms per step on 2 ranks: long enough to cancel, short to rerun
    work = tmp_path / "wf"
    proc = snakemake_fixture(work, slurm=True, config=config, background=True)
    try:
        job_id = _wait_for(lambda: (slurm_job_ids(work, "fluid") or [None])[0], 120, "the fluid job to be submitted")
        restarts = work / "runs" / "fluid"
        _wait_for(lambda: any(p.stat().st_size > 0 for p in restarts.glob("restart.*.bin")), 180,
                  "a restart file of the running LAMMPS job")
        assert run(["squeue", "-h", "-j", str(job_id), "-o", "%T"]).stdout.strip() == "RUNNING"
        run(["scancel", str(job_id)])
        proc.wait(timeout=300)
    finally:
        kill_group(proc)
    assert proc.returncode != 0  # the workflow saw the cancelled job
    assert sacct_state(job_id)[0] == "CANCELLED"
    assert not (work / "results" / "summary.csv").exists()

    again = snakemake_fixture(work, slurm=True, config=config)
    assert again.returncode == 0, again.stdout[-3000:]
    resumed = read_json(work / "results" / "fluid" / "final.json")
    cut = resumed["resumed_from_step"]
    assert cut is not None and 0 < cut < steps and cut % every == 0
    assert resumed["step"] == steps
    print(f"cancelled job {job_id}; resumed from step {cut} of {steps}")

    # the resumed run equals, bit for bit, one that stopped and restarted its run command at the same step
    # in-process (restart files hold the full state), and the uninterrupted run within 1e-6 relative: the
    # re-setup of the run (neighbour lists, SPH extrapolated velocity) perturbs it (measured 2.5e-9 at step 200/500)
    ref = snakemake_fixture(tmp_path / "ref", slurm=False, config=config)
    assert ref.returncode == 0, ref.stdout[-3000:]
    reference = read_json(tmp_path / "ref" / "results" / "fluid" / "final.json")
    for key in NUMERIC:
        assert resumed[key] == pytest.approx(reference[key], rel=1e-6), key
    split_dir = tmp_path / "split_at"
    run([sys.executable, str(FLUID_JOB), "run", "--workdir", str(split_dir), "--out", str(split_dir / "final.json"),
         "--np", "2", "--steps", str(steps), "--L", "10", "--split-at", str(cut)], timeout_s=300)
    split_final = read_json(split_dir / "final.json")
    for key in NUMERIC:
        assert resumed[key] == split_final[key], key


def test_blow_up_is_a_failed_job_and_stops_downstream(cluster, tmp_path):
    work = tmp_path / "wf"
    res = snakemake_fixture(work, slurm=True, config={"dt_us": 1.0})
    assert res.returncode != 0
    fluid_ids = slurm_job_ids(work, "fluid")
    assert len(fluid_ids) == 1
    assert sacct_state(fluid_ids[0])[0] == "FAILED"
    assert "SLURM status is: 'FAILED'" in res.stdout
    log = (work / "logs" / "fluid.log").read_text()
    assert "HEALTH: FAILED lost_atoms" in log
    assert slurm_job_ids(work, "summarize") == []  # downstream never submitted
    assert not (work / "results" / "fluid" / "final.json").exists()
    assert not (work / "results" / "summary.csv").exists()
