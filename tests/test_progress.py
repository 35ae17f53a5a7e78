"""Progress of long scene runs: steps, physical time in tau, ETA; a bar or a log line every 30 s."""

from __future__ import annotations

import io

import pytest

from rbcsed.pipeline.scene.progress import LOG_EVERY_S, Progress, last_step


class Clock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


def _series(path, steps, partial=False):
    text = "# Time-averaged data for fix diagnostics\n# TimeStep v_time_us c_thermo_pe\n"
    text += "".join(f"{s} {0.05 * s:.6g} -1.5\n" for s in steps)
    if partial:
        text += "123"  # a line LAMMPS is still writing
    path.write_text(text)


def test_last_step_skips_comments_and_a_line_being_written(tmp_path):
    p = tmp_path / "diagnostics.0.dat"
    assert last_step(p) is None  # not written yet
    p.write_text("# header only\n")
    assert last_step(p) is None
    _series(p, range(0, 510, 10), partial=True)
    assert last_step(p) == 500


def test_log_lines_every_30_s_with_physical_time_and_eta(tmp_path):
    p = tmp_path / "diagnostics.0.dat"
    out, clock = io.StringIO(), Clock()
    # 10,000 steps of 0.2 us physical (dt 0.04 us x S 5); tau_membrane 2000 us
    prog = Progress(p, n_steps=10_000, start_step=0, dt_physical_us=0.2, unit_us=2000.0, unit_name="tau_membrane",
                    stream=out, tty=False, clock=clock)
    prog.tick()
    assert out.getvalue() == ""  # nothing written yet: nothing reported
    _series(p, range(0, 1010, 10))
    prog.tick()
    first = out.getvalue().splitlines()
    assert first == ["rbcsed scene run: step 1000/10000 (10 %)  t = 0.1 tau_membrane (200 us)"]
    clock.t += LOG_EVERY_S / 2
    _series(p, range(0, 2010, 10))
    prog.tick()
    assert len(out.getvalue().splitlines()) == 1  # not before 30 s
    clock.t += LOG_EVERY_S / 2
    prog.tick()
    second = out.getvalue().splitlines()[-1]
    # 1000 steps in 30 s = 30 ms/step; 8000 steps left = 240 s
    assert second == ("rbcsed scene run: step 2000/10000 (20 %)  t = 0.2 tau_membrane (400 us)  30 ms/step  "
                      "ETA 4 min 00 s")
    _series(p, range(0, 10010, 10))
    prog.close()  # the final line whatever the interval
    assert out.getvalue().splitlines()[-1].startswith("rbcsed scene run: step 10000/10000 (100 %)  t = 1 tau")


def test_terminal_bar_is_redrawn_in_place(tmp_path):
    p = tmp_path / "diagnostics.0.dat"
    _series(p, range(0, 5010, 10))
    out, clock = io.StringIO(), Clock()
    prog = Progress(p, n_steps=10_000, start_step=0, dt_physical_us=0.2, unit_us=2000.0, unit_name="tau_membrane",
                    stream=out, tty=True, clock=clock)
    prog.tick()
    clock.t += 1.0
    prog.tick()
    prog.close()
    text = out.getvalue()
    assert text.count("\r[############............] step 5000/10000 (50 %)") == 3 and text.endswith("\n")
    assert text.count("\n") == 1


@pytest.mark.parametrize("over, unit", [
    ({"dt_physical_us": 0.2, "run_time_unit_us": 2312.0, "run_time_unit": "tau_membrane"}, "tau_membrane"),
    ({"dt_physical_us": 0.04, "run_time_unit_us": 50.0, "run_time_unit": "tau_cell_motion"}, "tau_cell_motion"),
])
def test_reporter_reads_the_scene_time_scales(tmp_path, over, unit):
    from artifact_docs import time_scales

    scales = time_scales(**over)
    prog = Progress.for_scene(scales, tmp_path / "d.dat", 0, 100, stream=io.StringIO(), tty=False)
    assert prog.unit_name == unit and prog.dt_physical_us == over["dt_physical_us"]
    assert prog.unit_us == over["run_time_unit_us"]
