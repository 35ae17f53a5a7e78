"""Supervised LAMMPS: stopping or killing `rbcsed scene run` leaves no LAMMPS process behind, a second run
of a folder in use is refused, and a resume afterwards finishes healthy with every step exactly once."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from rbcsed.cli import main
from rbcsed.lammps.run import descendants
from rbcsed.pipeline.scene.compose import compose
from rbcsed.pipeline.scene.spec import SceneSpec
from test_scene_run import TINY, _assert_complete

N_STEPS = 6000  # long enough not to end before the signal (the tiny scene runs a few thousand steps per second)


@pytest.fixture
def long_scene(tmp_path):
    scene = tmp_path / "long"
    compose(SceneSpec.from_json(TINY).with_overrides({"run": {"n_steps": N_STEPS}})).write(scene)
    return scene


def _lammps_processes(scene, pids=()) -> list[int]:
    """Living processes that run this scene (their command line names its input script) or are in ``pids``."""
    found = []
    needle = str(scene / "in.scene").encode()
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as fh:
                state = fh.read().rsplit(")", 1)[1].split()[0]
            with open(f"/proc/{entry}/cmdline", "rb") as fh:
                cmdline = fh.read()
        except OSError:
            continue
        if state != "Z" and (needle in cmdline or int(entry) in pids):
            found.append(int(entry))
    return found


def _start(scene, *extra):
    proc = subprocess.Popen([sys.executable, "-m", "rbcsed.cli", "scene", "run", str(scene), *extra],
                            start_new_session=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    restart = scene / "run" / "restart.a"  # written at step 100: LAMMPS is running
    t0 = time.time()
    while not (restart.exists() and restart.stat().st_size > 0) and time.time() - t0 < 120:
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.05)
    time.sleep(0.3)
    tree = descendants(proc.pid)
    assert tree and _lammps_processes(scene), "LAMMPS is not running"
    return proc, tree


def _wait_gone(scene, pids, within_s=10.0) -> list[int]:
    t0 = time.time()
    while time.time() - t0 < within_s:
        left = _lammps_processes(scene, pids)
        if not left:
            return []
        time.sleep(0.1)
    return _lammps_processes(scene, pids)


def _resume_and_check(scene):
    last = int(np.loadtxt(scene / "run" / "diagnostics.0.dat")[-1, 0])
    assert last < N_STEPS, "the run finished before it was stopped; the test needs a longer run"
    res = subprocess.run([sys.executable, "-m", "rbcsed.cli", "scene", "run", str(scene), "--resume", "--json"],
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout)["healthy"]
    _assert_complete(scene, n_steps=N_STEPS)


def test_sigterm_stops_lammps_and_a_second_run_is_refused_meanwhile(long_scene, capsys):
    proc, tree = _start(long_scene)
    # while the run is alive its folder is locked: a second run and a resume are refused with one line, exit 2
    for extra in ([], ["--resume"]):
        assert main(["scene", "run", str(long_scene), *extra]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "scene directory" in err[0] and "in use" in err[0], err
    proc.send_signal(signal.SIGTERM)
    proc.communicate(timeout=30)
    assert proc.returncode == 128 + signal.SIGTERM
    assert _wait_gone(long_scene, tree) == []
    health = json.loads((long_scene / "health.json").read_text())
    assert health["status"] == "incomplete" and health["signal"] == signal.SIGTERM
    _resume_and_check(long_scene)


def test_sigkill_of_rbcsed_alone_leaves_no_lammps(long_scene):
    # 2 ranks: rbcsed starts mpirun (hydra), whose proxy and ranks sit in process groups of their own (the 1-rank
    # case, LAMMPS started directly, is the stand-in test below)
    proc, tree = _start(long_scene, "--np", "2")
    os.kill(proc.pid, signal.SIGKILL)  # the parent alone: LAMMPS must notice (parent-death signal) and stop
    proc.communicate(timeout=30)
    assert _wait_gone(long_scene, tree) == [], "LAMMPS outlived a SIGKILLed rbcsed"
    _resume_and_check(long_scene)


# --- the supervisor itself, on a stand-in for LAMMPS (sleep; under mpirun: hydra's proxy and two ranks) -----------
CHILD = """
import sys
from rbcsed.lammps.run import Interrupted, supervised_run
try:
    supervised_run(sys.argv[1:], cwd=".", env=None)
except Interrupted as exc:
    sys.exit(128 + exc.signum)
"""


def _sleepers(tag: str) -> list[int]:
    found = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as fh:
                state = fh.read().rsplit(")", 1)[1].split()[0]
            with open(f"/proc/{entry}/cmdline", "rb") as fh:
                args = fh.read().split(b"\0")
        except OSError:
            continue
        if state != "Z" and args[0].endswith(b"sleep") and tag.encode() in args:  # the stand-ins themselves
            found.append(int(entry))
    return found


def _until(predicate, within_s=10.0):
    t0 = time.time()
    while time.time() - t0 < within_s:
        if predicate():
            return True
        time.sleep(0.05)
    return predicate()


def _stand_in(ranks: int, tag: str) -> list[str]:
    from rbcsed.lammps.env import mpirun_binary

    return ([str(mpirun_binary()), "-n", str(ranks)] if ranks > 1 else []) + ["sleep", tag]


@pytest.mark.parametrize("sig, ranks", [(signal.SIGINT, 2), (signal.SIGHUP, 2), (signal.SIGHUP, 1),
                                        (signal.SIGKILL, 1)])  # SIGTERM, and SIGKILL at 2 ranks: on LAMMPS above
def test_supervisor_leaves_no_process_behind(sig, ranks):
    tag = f"{600 + 10 * ranks + int(sig)}.{os.getpid()}"  # a sleep time no other process uses
    proc = subprocess.Popen([sys.executable, "-c", CHILD, *_stand_in(ranks, tag)], start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    assert _until(lambda: len(_sleepers(tag)) == ranks), "the stand-in did not start"
    proc.send_signal(sig)  # SIGKILL: the supervisor dies at once, the children must notice (parent-death signal)
    proc.wait(timeout=20)
    assert proc.returncode == (-sig if sig == signal.SIGKILL else 128 + sig)
    assert _until(lambda: not _sleepers(tag)), f"left running: {_sleepers(tag)}"


def test_timeout_ends_the_whole_tree():
    from rbcsed.lammps.run import supervised_run

    tag = f"700.{os.getpid()}"
    t0 = time.time()
    with pytest.raises(subprocess.TimeoutExpired):
        supervised_run(_stand_in(2, tag), cwd=".", env=None, timeout_s=1.0)
    assert time.time() - t0 < 10
    assert _until(lambda: not _sleepers(tag), 5.0), f"left running: {_sleepers(tag)}"
