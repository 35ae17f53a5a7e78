"""The membrane's stiffest mode: which term of the energy sets the time step, exactly and by the guard's bound.

The membrane guard (rbcsed.components.membrane.membrane_timestep_guard_us) is dt = 0.25 x 2 / omega_max with omega_max
an upper bound (Gershgorin row sums per term, rank-one global area and volume terms). This benchmark computes the exact
omega_max^2 = lambda_max(H) / m of the numpy reference energy (rbcsed.components.membrane: F-BJ Eqs. 1-5, Fedosov et al.
2010, Biophys. J. 98:2215) at the rest shape, by Lanczos (scipy eigsh) on Hessian-vector products taken as central
differences of a central-difference gradient. It also prints the bound with each term switched off, so the share of each
term in omega_max^2 shows which one sets the step.

One JSON line per volume modulus: kv, omega exact and bound (1/us), the guard (us), and omega^2 shares of the
volume, global area, local area and bending terms (the springs are the rest). ~40 s per line (162 vertices).

    .venv/bin/python benchmarks/membrane_modes.py [--nv 162] [--kv-pa 5e4 2.5e3]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time

import numpy as np
from scipy.sparse.linalg import LinearOperator, eigsh

from rbcsed.components.membrane import (
    SCENE_MODULI_SET,
    SCENE_VOLUME_MODULUS_PA,
    area_volume_energy,
    bending_energy,
    membrane_coefficients,
    membrane_stiffest_frequency_per_us,
    membrane_timestep_guard_us,
    published_moduli,
    wlcpow_energy,
)
from rbcsed.pipeline.scene.compose import CELL_DENSITY_PG_PER_UM3, cell_template


def energy_function(mesh, coeffs):
    """U(x) of one cell (flattened coordinates, um) in micro units: springs + bending + area and volume terms."""
    e, tri, quads = mesh.edges, mesh.triangles, mesh.dihedrals
    ks, lmax, kp, m = (coeffs.bond_coeffs[coeffs.bond_type_of_edge - 1, k] for k in range(4))
    theta0 = coeffs.theta0_of_quad()

    def U(flat):
        x = flat.reshape(-1, 3)
        lengths = np.linalg.norm(x[e[:, 0]] - x[e[:, 1]], axis=1)
        u = np.sum(wlcpow_energy(lengths, ks, lmax, kp, m)) + bending_energy(x, quads, coeffs.dihedral_K, theta0)
        return u + sum(area_volume_energy(x, tri, coeffs).values())

    return U


def exact_omega_per_us(mesh, coeffs, vertex_mass_pg: float, h_um: float = 1e-5, eps_um: float = 1e-3) -> float:
    """sqrt(lambda_max(H) / m) at the rest shape (Lanczos on finite-difference Hessian-vector products)."""
    U = energy_function(mesh, coeffs)
    x0 = mesh.vertices_um.ravel().copy()
    n = x0.size

    def grad(x):
        g = np.empty(n)
        for i in range(n):
            xp, xm = x.copy(), x.copy()
            xp[i] += h_um
            xm[i] -= h_um
            g[i] = (U(xp) - U(xm)) / (2 * h_um)
        return g

    def hv(v):
        v = np.ravel(v)
        norm = np.linalg.norm(v)
        d = eps_um * v / norm
        return (grad(x0 + d) - grad(x0 - d)) / (2 * eps_um) * norm

    lam = eigsh(LinearOperator((n, n), matvec=hv, dtype=float), k=1, which="LA", tol=1e-3,
                return_eigenvectors=False)[0]
    return float(np.sqrt(lam / vertex_mass_pg))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--nv", type=int, default=162, help="vertices per cell (the scenes' mesh)")
    ap.add_argument("--kv-pa", type=float, nargs="+", default=[5e4, SCENE_VOLUME_MODULUS_PA],
                    help="volume moduli to compare (Pa)")
    args = ap.parse_args()
    mesh = cell_template(args.nv)
    mass = CELL_DENSITY_PG_PER_UM3 * mesh.volume_um3 / mesh.nv
    for kv in args.kv_pa:
        t0 = time.perf_counter()
        coeffs = membrane_coefficients(mesh, published_moduli(SCENE_MODULI_SET, volume_modulus_Pa=kv))
        bound = membrane_stiffest_frequency_per_us(mesh, coeffs, mass)
        shares = {}
        for term, field in (("volume", "kv"), ("area_global", "ka"), ("area_local", "kd"), ("bending", "dihedral_K")):
            without = membrane_stiffest_frequency_per_us(mesh, dataclasses.replace(coeffs, **{field: 0.0}), mass)
            shares[term] = round(1.0 - (without / bound) ** 2, 4)
        print(json.dumps({
            "nv": args.nv, "moduli_set": SCENE_MODULI_SET, "kv_Pa": kv, "vertex_mass_pg": round(mass, 4),
            "omega_exact_per_us": round(exact_omega_per_us(mesh, coeffs, mass), 4),
            "omega_bound_per_us": round(bound, 4),
            "guard_dt_us": round(membrane_timestep_guard_us(mesh, coeffs, mass), 5),
            "omega2_share_of_bound": shares, "wall_s": round(time.perf_counter() - t0, 1)}), flush=True)


if __name__ == "__main__":
    main()
