"""How smooth is the cell-cell attraction? The energy landscape of two rigid cells in face-to-face contact.

The attraction is a Morse potential between vertex pairs of different cells, the contact a WCA core between them
(``rbcsed.pipeline.scene.compose.contact_parameters``; Fedosov et al. 2011, PNAS 108:35). A
sum of pair potentials over two discrete meshes is corrugated on the scale of the vertex spacing (an "egg-box"):
when its range is shorter than the edge length, the energy depends on the registry of the two meshes, not only on
the overlap of the surfaces. A corrugation of many kBT locks cells in the registry of their first contact: they can
neither slide nor roll into face-to-face stacks (rouleaux), and the structure cannot rearrange.

Measured here: two cells of the scene template (biconcave, axis z) stacked face to face, the upper one rotated
about the common axis by theta in 0-72 degrees (for an axisymmetric shape only the registry changes with theta),
at each theta the gap that minimises the energy. Printed, one JSON line per case: the binding energy (the deepest
minimum, kBT), the registry corrugation max - min over theta (kBT) and its ratio to the binding, the gap between
the nearest vertices at the minimum, and (``gauss``) the adhesion energy per area. Cases: the Morse reference
(162 vertices, width 0.5 um, cutoff 1.2 um, 2.5 kBT per pair) and, for comparison at the same binding energy, a
finer mesh (642 vertices) and a wider Morse well (width = edge); then the presets' ``gauss`` potential
(:mod:`rbcsed.components.adhesion`: soft Gaussian repulsion + wider Gaussian attraction, calibrated per area) at 162 and
642 vertices, as the scenes build it (no rescaling: its binding at 162 vertices checks the calibration).

    .venv/bin/python benchmarks/adhesion_corrugation.py
"""

from __future__ import annotations

import argparse
import json
import time

from rbcsed.components import adhesion
from rbcsed.components.cellshape import cell_template, mean_edge_um
from rbcsed.pipeline.config import load_config
from rbcsed.pipeline.scene.compose import CONTACT_EPSILON_KBT, CONTACT_SIGMA_PER_EDGE
from rbcsed.pipeline.scene.spec import AttractionSpec


def morse_params(*, eps_kBT, r0_um, width_um, cutoff_um) -> dict:
    return {"potential": "morse", "epsilon_kBT": eps_kBT, "r0_um": r0_um, "width_um": width_um,
            "cutoff_um": cutoff_um}


def landscape(n_vertices: int, params: dict) -> dict:
    """:func:`rbcsed.components.adhesion.face_to_face_landscape` of two template cells with the scenes' WCA core."""
    mesh = cell_template(n_vertices)
    edge_um = mean_edge_um(mesh)
    sigma_um = CONTACT_SIGMA_PER_EDGE * edge_um
    out = {"n_vertices": n_vertices, "edge_um": edge_um, "potential": params["potential"],
           "cutoff_um": params["cutoff_um"], "wca_cutoff_um": 2.0 ** (1.0 / 6.0) * sigma_um,
           **adhesion.face_to_face_landscape(mesh, params, sigma_um=sigma_um, core_epsilon_kBT=CONTACT_EPSILON_KBT)}
    if params["potential"] == "morse":
        out.update(eps_kBT_per_pair=params["epsilon_kBT"], width_um=params["width_um"])
    else:
        out.update({k: params[k] for k in ("repulsion_kBT_per_pair", "attraction_kBT_per_pair", "repulsion_width_um",
                                           "attraction_width_um", "gap_um", "adhesion_energy_kBT_per_um2",
                                           "adhesion_energy_J_per_m2", "contact_distance_um")})
    return out


def main() -> None:
    default = AttractionSpec()
    base = dict(r0_um=default.r0_um, width_um=default.width_um, cutoff_um=default.cutoff_um)
    t0 = time.perf_counter()
    ref = landscape(162, morse_params(eps_kBT=default.epsilon_kBT, **base))
    print(json.dumps({"case": "morse_reference", **ref, "wall_s": time.perf_counter() - t0}), flush=True)
    for name, nv, params in [
        ("morse_finer_mesh_642", 642, base),
        ("morse_wider_well_162", 162, dict(r0_um=default.r0_um, width_um=1.0, cutoff_um=default.r0_um + 3.4)),
    ]:
        t0 = time.perf_counter()
        unit = landscape(nv, morse_params(eps_kBT=1.0, **params))  # then scaled to the reference's binding energy
        eps = ref["binding_kBT"] / unit["binding_kBT"]
        out = landscape(nv, morse_params(eps_kBT=eps, **params))
        print(json.dumps({"case": name, **out, "wall_s": time.perf_counter() - t0}), flush=True)
    demo = load_config(overrides={"preset": "demo"})["scene"]["attraction"]
    gauss = AttractionSpec(**{"epsilon_kBT": default.epsilon_kBT, **demo})
    gauss.validate()
    for nv in (162, 642):
        t0 = time.perf_counter()
        params = adhesion.attraction_parameters(gauss, cell_template(nv), 310.0)
        out = landscape(nv, params)
        print(json.dumps({"case": f"gauss_presets_{nv}", **out,
                          "binding_over_morse_reference": out["binding_kBT"] / ref["binding_kBT"],
                          "wall_s": time.perf_counter() - t0}), flush=True)


if __name__ == "__main__":
    argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter).parse_args()
    main()
