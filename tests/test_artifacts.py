"""The workflow's artifacts (rbcsed.core.artifact): one dataclass per JSON file, each with a schema version and a
JSON Schema (draft 2020-12) shipped in the package. Every artifact round-trips (to_json -> JSON text -> from_json
gives the same object), what it writes validates against its schema, and a document with a missing, misspelled or
old-spelled field is refused with an error that names the file and the field."""

from __future__ import annotations

import json
import math
from importlib import resources

import jsonschema
import numpy as np
import pytest

import artifact_docs as docs
from rbcsed.core import constants
from rbcsed.core.artifact import Artifact, json_value
from rbcsed.core.inputs import InputError
from rbcsed.models.carman_kozeny import CarmanKozenyFit, fit_carman_kozeny
from rbcsed.models.esr_fit import CollapseFitRecord, fit_recording, synthetic_recording
from rbcsed.pipeline.analysis.percolation import PercolationRecord
from rbcsed.pipeline.analysis.permeability import PermeabilityResult, permeability_from_series
from rbcsed.pipeline.provenance import ProvenanceRecord, collect
from rbcsed.pipeline.scene.compose import SceneRecord
from rbcsed.pipeline.scene.health import HealthRecord, assess

BUILDERS = {
    "percolation": (PercolationRecord, docs.percolation, "percolation.schema.json"),
    "permeability": (PermeabilityResult, docs.permeability, "permeability.schema.json"),
    "carman_kozeny": (CarmanKozenyFit, docs.carman_kozeny, "carman_kozeny_fit.schema.json"),
    "collapse_fit": (CollapseFitRecord, docs.collapse_fit, "collapse_fit.schema.json"),
    "health": (HealthRecord, docs.health, "health.schema.json"),
    "scene": (SceneRecord, docs.scene, "scene.schema.json"),
    "provenance": (ProvenanceRecord, lambda: collect(config={"preset": "demo"}, with_lammps=False),
                   "provenance.schema.json"),
}
NAMES = list(BUILDERS)


def _schema_errors(doc: dict, cls) -> list:
    """Violations of the shipped schema, checked with jsonschema alone (not through rbcsed's reader)."""
    schema = cls.schema()
    jsonschema.Draft202012Validator.check_schema(schema)
    return list(jsonschema.Draft202012Validator(schema).iter_errors(doc))


@pytest.mark.parametrize("name", NAMES)
def test_each_artifact_is_a_versioned_dataclass_with_a_shipped_schema(name):
    cls, _, schema_file = BUILDERS[name]
    assert issubclass(cls, Artifact) and cls.SCHEMA == schema_file and cls.SCHEMA_VERSION >= 1
    shipped = resources.files("rbcsed").joinpath("schemas", schema_file)
    assert shipped.is_file()
    schema = json.loads(shipped.read_text())
    assert schema["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    assert schema["properties"]["schema_version"] == {"const": cls.SCHEMA_VERSION,
                                                      "description": "version of this record's layout"}
    assert schema["required"][0] == "schema_version"


@pytest.mark.parametrize("name", NAMES)
def test_round_trip_through_json_text(name, tmp_path):
    cls, build, _ = BUILDERS[name]
    obj = build()
    doc = obj.to_json()
    assert doc["schema_version"] == cls.SCHEMA_VERSION and list(doc)[0] == "schema_version"
    assert json.loads(json.dumps(doc, allow_nan=False)) == doc  # plain JSON data, no NaN
    assert cls.from_json(json.loads(obj.dumps())) == obj
    path = obj.write(tmp_path / f"{name}.json")
    assert cls.read(path) == obj and not list(tmp_path.glob(".*.tmp"))


@pytest.mark.parametrize("name", NAMES)
def test_the_written_document_validates_against_its_schema(name):
    cls, build, _ = BUILDERS[name]
    assert _schema_errors(build().to_json(), cls) == []


@pytest.mark.parametrize("name", NAMES)
def test_every_field_is_required_and_a_missing_one_is_named(name, tmp_path):
    cls, build, _ = BUILDERS[name]
    doc = build().to_json()
    fields = [k for k in doc if k in cls.schema()["required"]]
    assert set(fields) == set(cls.schema()["required"])
    for field in fields:
        broken = {k: v for k, v in doc.items() if k != field}
        path = tmp_path / f"no_{field}.json"
        path.write_text(json.dumps(broken))
        with pytest.raises(InputError) as exc:
            cls.read(path)
        assert str(exc.value) == f"{path}: key {field} is missing (a required key)"
        assert _schema_errors(broken, cls)  # the schema alone refuses it too


@pytest.mark.parametrize("name", NAMES)
def test_a_misspelled_field_is_refused_naming_the_field(name, tmp_path):
    cls, build, _ = BUILDERS[name]
    doc = build().to_json()
    field = [k for k in doc if k in cls.schema()["required"]][-1]
    misspelled = {(k + "_typo" if k == field else k): v for k, v in doc.items()}
    path = tmp_path / "typo.json"
    path.write_text(json.dumps(misspelled))
    with pytest.raises(InputError, match=rf"typo\.json: key {field}\b"):
        cls.read(path)


@pytest.mark.parametrize("name", NAMES)
def test_another_schema_version_and_a_value_of_the_wrong_type_are_refused(name):
    cls, build, _ = BUILDERS[name]
    doc = build().to_json()
    with pytest.raises(InputError, match=f"key schema_version = 0 is not allowed: must be {cls.SCHEMA_VERSION}"):
        cls.from_json({**doc, "schema_version": 0}, source="old.json")
    field = list(doc)[1]
    wrong = 7 if isinstance(doc[field], str) else "x"
    with pytest.raises(InputError, match=rf"bad\.json: key {field} = {wrong!r} is not allowed: must be"):
        cls.from_json({**doc, field: wrong}, source="bad.json")
    with pytest.raises(InputError, match="must hold a mapping"):
        cls.from_json([doc], source="list.json")


@pytest.mark.parametrize("old, new, build", [
    ("t0", "t0_s", docs.collapse_fit_doc),  # field names carry units
    ("t0_err", "t0_err_s", docs.collapse_fit_doc),
    ("k", "k_um2", docs.permeability_doc),  # the report's old alternatives: one spelling each
    ("Re", "reynolds", docs.permeability_doc),
    ("independent_frames", "n_independent", docs.percolation_doc),
])
def test_old_spellings_are_refused(old, new, build):
    doc = build()
    renamed = {(old if k == new else k): v for k, v in doc.items()}
    cls = {docs.collapse_fit_doc: CollapseFitRecord, docs.permeability_doc: PermeabilityResult,
           docs.percolation_doc: PercolationRecord}[build]
    with pytest.raises(InputError, match=rf"key {new} is missing"):
        cls.from_json(renamed, source="old.json")


def test_not_determined_is_null_in_the_json_and_nan_in_python():
    fit = docs.collapse_fit(gamma=float("nan"), gamma_err=float("inf"), phim=float("nan"))
    doc = fit.to_json()
    assert doc["gamma"] is None and doc["gamma_err"] is None and doc["phim"] is None
    back = CollapseFitRecord.from_json(doc)
    assert math.isnan(back.gamma) and math.isnan(back.phim) and back.to_json() == doc
    health = HealthRecord.from_json(docs.health_doc(energy_drift_rel=float("nan"), wall_s=None))
    assert health.energy_drift_rel is None and health.wall_s is None  # optional measurements stay None
    with pytest.raises(InputError, match="key phim = nan is not allowed: must be a finite number"):
        CollapseFitRecord.from_json({**doc, "phim": float("nan")}, source="nan.json")
    assert json_value({"a": np.float64(1.5), "b": np.arange(2), "c": (1, float("nan"))}) == {
        "a": 1.5, "b": [0, 1], "c": [1, None]}


def test_permeability_labels_follow_the_fields_and_come_back():
    r = docs.permeability(labels={"kind": "sedimentation", "seed": 3, "phi_hydrodynamic": 0.31})
    doc = r.to_json()
    assert list(doc)[-3:] == ["kind", "seed", "phi_hydrodynamic"] and "labels" not in doc
    assert PermeabilityResult.from_json(doc).labels == {"kind": "sedimentation", "seed": 3, "phi_hydrodynamic": 0.31}
    with pytest.raises(InputError, match=r"key seed = \[3\]"):  # a label is a scalar
        PermeabilityResult.from_json({**doc, "seed": [3]})


def test_the_scene_record_checks_its_spec_and_gives_its_time_scales():
    rec = docs.scene()
    assert rec.time_scales == docs.time_scales()
    doc = rec.to_json()
    bad = {**doc, "spec": {**doc["spec"], "box": {**doc["spec"]["box"], "phi": 0.9}}}
    with pytest.raises(InputError, match=r"scene\.json: key spec\.box\.phi = 0\.9 is not allowed"):
        SceneRecord.from_json(bad, source="scene.json")
    scales = {k: v for k, v in doc["derived"]["time_scales"].items() if k != "reynolds"}
    with pytest.raises(InputError, match=r"key derived\.time_scales\.reynolds is missing"):
        SceneRecord.from_json({**doc, "derived": {**doc["derived"], "time_scales": scales}})


# --- what the producers write validates ----------------------------------------------------------------------------
def test_producers_write_valid_records(tmp_path):
    phi = np.array([0.15, 0.25, 0.35, 0.45])
    k = 2.0 * (0.8 - phi) ** 3 / phi**2
    ck = fit_carman_kozeny(phi, k, 0.05 * k)
    assert _schema_errors(ck.to_json(), CarmanKozenyFit) == [] and CarmanKozenyFit.from_json(ck.to_json()) == ck

    physics = dict(h0_m=constants.PAPER_H0_M, drho_kg_per_m3=constants.PAPER_DRHO_KG_PER_M3,
                   viscosity_Pa_s=constants.PAPER_VISCOSITY_PA_S, g_m_per_s2=constants.PAPER_G_M_PER_S2,
                   r_rbc_m=constants.PAPER_R_RBC_M)
    t, h = synthetic_recording(phi0=0.45, phim=constants.PAPER_PHIM, gamma=constants.PAPER_GAMMA,
                               t0_s=constants.SYNTHETIC_T0_S, noise_m=constants.SYNTHETIC_NOISE_M,
                               t_start_s=constants.SYNTHETIC_T_START_S, t_end_s=constants.SYNTHETIC_T_END_S,
                               dt_s=constants.SYNTHETIC_DT_S, outlier_m=constants.SYNTHETIC_OUTLIER_M, seed=1,
                               **physics)
    collapse = fit_recording(t, h, phi0=0.45, **physics).record()
    assert _schema_errors(collapse.to_json(), CollapseFitRecord) == []
    assert CollapseFitRecord.from_json(collapse.to_json()) == collapse

    rng = np.random.default_rng(0)
    step = np.arange(400) * 10
    perm = permeability_from_series(step, 0.01 + 1e-4 * rng.normal(size=step.size), 0.5, phi=0.3,
                                    viscosity_pg_per_um_us=1.2, dt_us=0.01, wall_s=5.0,
                                    gravity_amplification=1.0, labels={"seed": 1, "kind": "x"})
    assert _schema_errors(perm.to_json(), PermeabilityResult) == []
    assert PermeabilityResult.from_json(json.loads(perm.dumps())).to_json() == perm.to_json()

    healthy = assess(docs.health(healthy=False))
    failed = assess(docs.health(healthy=False, area_drift_max=0.2))
    assert healthy.healthy and not failed.healthy and failed.status == "failed" and failed.cause == "area_drift"
    for rec in (healthy, failed):
        assert HealthRecord.from_json(json.loads(rec.dumps())) == rec


def test_a_composed_scene_writes_a_valid_scene_record(tmp_path):
    from rbcsed.pipeline.scene.compose import compose
    from rbcsed.pipeline.scene.run import load_resolved
    from rbcsed.pipeline.scene.spec import SceneSpec

    spec = SceneSpec.from_json({"box": {"L_um": 12.0, "phi": 0.1}, "cells": {"vertices_per_cell": 100},
                                "run": {"n_steps": 100, "pack_steps": 200},
                                "output": {"thermo_every": 50, "trajectory_every": 50, "series_every": 10,
                                           "restart_every": 100}})
    record = compose(spec).write(tmp_path)
    doc = json.loads((tmp_path / "scene.json").read_text())
    assert _schema_errors(doc, SceneRecord) == []
    assert load_resolved(tmp_path) == record and record.spec == spec


def test_artifacts_are_sorted_by_what_they_hold_not_by_their_names(tmp_path):
    from rbcsed.core.artifact import kind_of, split_by_kind

    # every kind is recognised by its schema alone, and by no other kind's schema
    paths = {}
    for name, (_, build, _) in BUILDERS.items():
        paths[name] = tmp_path / f"{name}_{len(paths)}.json"
        build().write(paths[name])
    classes = [cls for cls, _, _ in BUILDERS.values()]
    for name, (cls, _, _) in BUILDERS.items():
        assert kind_of(paths[name], classes) is cls
    # a Carman-Kozeny fit in a folder named like the ESR fits, and the other way round: sorted by content
    esr_dir, ck_dir = tmp_path / "esr", tmp_path / "carman_kozeny"
    esr_dir.mkdir()
    ck_dir.mkdir()
    ck, esr = esr_dir / "fit.json", ck_dir / "fit.json"
    docs.carman_kozeny().write(ck)
    docs.collapse_fit().write(esr)
    kinds = split_by_kind([ck, esr], (CarmanKozenyFit, CollapseFitRecord))
    assert kinds == {CarmanKozenyFit: [ck], CollapseFitRecord: [esr]}
    # a document of none of the expected kinds is refused, naming the file
    with pytest.raises(InputError, match=r"fit\.json.*none of the expected artifacts"):
        split_by_kind([esr], (CarmanKozenyFit, PermeabilityResult))


def test_the_report_has_no_tolerant_reader():
    from rbcsed.pipeline import report

    assert not hasattr(report, "first")


# --- the collapse curve (rbcsed collapse curve --json) ---------------------------------------------------------------
def _collapse_curve():
    from rbcsed.models import collapse

    params = collapse.validate_parameters(phi0=0.45, phim=0.86, gamma=0.42, t0_s=600.0, h0_m=constants.PAPER_H0_M,
                                          drho_kg_per_m3=constants.PAPER_DRHO_KG_PER_M3,
                                          viscosity_Pa_s=constants.PAPER_VISCOSITY_PA_S,
                                          g_m_per_s2=constants.PAPER_G_M_PER_S2, r_rbc_m=constants.PAPER_R_RBC_M)
    return collapse, params, collapse.collapse_curve([0.0, 600.0, 3600.0, 7200.0], params)


def test_the_collapse_curve_round_trips_and_is_refused_when_incomplete(tmp_path, capsys):
    collapse, params, curve = _collapse_curve()
    cls = collapse.CollapseCurve
    assert issubclass(cls, Artifact) and cls.SCHEMA == "collapse_curve.schema.json" and cls.SCHEMA_VERSION == 1
    schema = json.loads(resources.files("rbcsed").joinpath("schemas", cls.SCHEMA).read_text())
    assert schema["properties"]["schema_version"] == {"const": 1, "description": "version of this record's layout"}
    assert schema["required"][0] == "schema_version"
    # the model's numbers, unchanged: solve() at the same times
    state = collapse.solve(np.array(curve.t_s), params)
    assert curve.h_m == state.height_m.tolist() and curve.dh_m == state.plasma_layer_m.tolist()
    assert curve.viscosity_Pa_s == constants.PAPER_VISCOSITY_PA_S and curve.t0_s == 600.0
    doc = curve.to_json()
    assert list(doc) == ["schema_version", "phi0", "phim", "gamma", "t0_s", "h0_m", "drho_kg_per_m3",
                         "viscosity_Pa_s", "g_m_per_s2", "r_rbc_m", "t_s", "h_m", "dh_m"]
    assert _schema_errors(doc, cls) == [] and json.loads(json.dumps(doc, allow_nan=False)) == doc
    assert cls.from_json(json.loads(curve.dumps())) == curve
    path = curve.write(tmp_path / "phi0~0.45.json")
    assert cls.read(path) == curve
    # what the command prints is this record
    from rbcsed.cli import main

    assert main(["collapse", "curve", "--phi0", "0.45", "--phim", "0.86", "--gamma", "0.42", "--t0", "600",
                 "--t", "0", "600", "3600", "7200", "--json"]) == 0
    assert cls.from_json(json.loads(capsys.readouterr().out)) == curve
    # every field required, the old unit-less keys refused, one height and one plasma layer per time
    for field in schema["required"]:
        with pytest.raises(InputError, match=rf"key {field} is missing"):
            cls.from_json({k: v for k, v in doc.items() if k != field}, source="curve.json")
    old = {"t": doc["t_s"], "h": doc["h_m"], "dh": doc["dh_m"],
           **{k: v for k, v in doc.items() if k not in ("t_s", "h_m", "dh_m")}}
    with pytest.raises(InputError, match=r"curve\.json: key t_s is missing"):
        cls.from_json(old, source="curve.json")
    with pytest.raises(InputError, match=r"curve\.json: key dh_m holds 3 values for 4 times"):
        cls.from_json({**doc, "dh_m": doc["dh_m"][:3]}, source="curve.json")

