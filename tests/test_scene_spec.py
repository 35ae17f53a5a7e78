"""Scene spec: validated fields with units, allowed ranges in the errors, YAML round trip, workflow helper."""

import subprocess
import sys

import pytest

from rbcsed.core.errors import ParameterError
from rbcsed.pipeline.scene.spec import SceneSpec, box_edge_for, cell_count, dump_spec, from_workflow_config, load_spec


def test_defaults_validate_and_round_trip(tmp_path):
    spec = SceneSpec().validate()
    path = tmp_path / "spec.yaml"
    dump_spec(spec, path)
    again = load_spec(path)
    assert again == spec
    assert again.to_json()["attraction"]["epsilon_kBT"] == 2.5  # paper default (Darras et al. 2022, Fig. 3b)


@pytest.mark.parametrize("section,key,value,allowed", [
    ("box", "phi", 0.6, "<= 0.55"),
    ("box", "phi", 0.01, ">= 0.05"),
    ("cells", "vertices_per_cell", 20, ">= 100"),
    ("cells", "volume_modulus_Pa", 100.0, ">= 500"),
    ("attraction", "epsilon_kBT", -1.0, ">= 0"),
    ("fluid", "kind", "water", "sdpd, morris, none"),
    ("gravity", "amplification", 0.5, ">= 1"),
    ("run", "dt_us", 0.0, "> 0"),
])
def test_out_of_range_values_name_the_allowed_range(section, key, value, allowed):
    with pytest.raises(ParameterError) as exc:
        SceneSpec.from_json({section: {key: value}})
    assert f"{section}.{key}" in str(exc.value) and allowed in str(exc.value)


def test_inconsistent_sections_are_refused():
    with pytest.raises(ParameterError, match="must be false for kind equilibrium"):
        SceneSpec.from_json({"kind": "equilibrium", "gravity": {"enabled": True}})
    with pytest.raises(ParameterError, match="must be sdpd or morris"):
        SceneSpec.from_json({"kind": "sedimentation", "gravity": {"enabled": True}, "fluid": {"kind": "none"}})
    with pytest.raises(ParameterError, match="multiple of output.trajectory_every"):
        SceneSpec.from_json({"output": {"trajectory_every": 300, "restart_every": 1000}})
    with pytest.raises(ParameterError, match="must be one of"):
        SceneSpec.from_json({"box": {"phii": 0.3}})  # a typo never passes silently


def test_from_workflow_config_applies_sweep_point_and_kind_overrides():
    section = {"box": {"L_um": 20.0}, "gravity": {"amplification": 1e4},
               "by_kind": {"sedimentation": {"fluid": {"kind": "sdpd"}}}}
    eq = from_workflow_config(section, kind="equilibrium", phi=0.3, epsilon_kBT=0.0, seed=7)
    sed = from_workflow_config(section, kind="sedimentation", phi=0.3, epsilon_kBT=2.5, seed=7)
    assert (eq.box.phi, eq.seed, eq.gravity.enabled, eq.fluid.kind) == (0.3, 7, False, "none")
    assert not eq.components_wanted["attraction"]  # epsilon 0 leaves the Morse component out
    assert (sed.gravity.enabled, sed.fluid.kind, sed.gravity.amplification) == (True, "sdpd", 1e4)
    with pytest.raises(ParameterError, match="box.phi"):
        from_workflow_config(section, kind="equilibrium", phi=0.9, epsilon_kBT=2.5, seed=1)


def test_cell_count_and_box_edge_give_the_hematocrit_exactly():
    n = cell_count(0.3, 20.0, 94.1)  # round(0.3 * 8000 / 94.1) = 26
    assert n == 26
    L = box_edge_for(0.3, n, 94.1)
    assert n * 94.1 / L**3 == pytest.approx(0.3, rel=1e-12)
    assert abs(L - 20.0) / 20.0 < 0.01


def test_cli_spec_writes_yaml_and_refuses_bad_phi_in_one_line(tmp_path):
    cfg = tmp_path / "config.yaml"
    cfg.write_text("scene:\n  box: {L_um: 16.0}\n  cells: {vertices_per_cell: 162}\n")
    out = tmp_path / "spec.yaml"
    cmd = [sys.executable, "-m", "rbcsed.cli", "scene", "spec", str(cfg), "--kind", "equilibrium", "--phi", "0.25",
           "--epsilon-kBT", "2.5", "--seed", "3", "--out", str(out)]
    res = subprocess.run(cmd, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert load_spec(out).box.phi == 0.25
    bad = subprocess.run(cmd[:9] + ["0.7"] + cmd[10:], capture_output=True, text=True)
    assert bad.returncode == 2
    assert bad.stderr.count("\n") == 1 and "box.phi" in bad.stderr and "<= 0.55" in bad.stderr
