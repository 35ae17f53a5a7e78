"""pair rbc/morris (plugin) against LAMMPS's sph/taitwater/morris: the same Morris SPH fluid (Morris, Fox & Zhu 1997;
Lucy kernel, Tait equation of state), so the same forces, density and energy rates to rounding, on 1 and 2 ranks
(each against the mainline style on as many ranks: the order of the sums follows the decomposition), alone and
under pair hybrid/overlay as the scenes use it (a cheaper loop, the same physics).

The reference is the mainline style itself on the same configuration: random positions (many pairs at every
distance inside the support, pressures of both signs from densities 0.97-1.03 rho0), random velocities, two
particle types with their own viscosities, 12 steps of fix sph (so that vest, rho and esph evolve through the pair's
own rates). The trajectories of a deterministic fluid must then agree to ~1e-12 of their scale."""

import numpy as np
import pytest

from rbcsed.lammps.run import run_lammps
from rbcsed.plugin import ensure_plugin

PROBE = """units micro
atom_style sph
boundary p p p
newton {newton}
atom_modify map array
read_data probe.data
mass 1 1.0
mass 2 1.3
plugin load {plugin}
{pair}
neighbor 0.3 bin
neigh_modify every 1 delay 0 check yes
comm_modify vel yes
fix integrate all sph
timestep 0.004
compute props all property/atom rho drho esph desph
compute vir all pressure NULL virial
thermo_style custom step c_vir[*]
thermo_modify format float %.17g
thermo 12
run 12
write_dump all custom final.dump id x y z vx vy vz fx fy fz c_props[1] c_props[2] c_props[3] c_props[4] \
modify sort id format float %.17g
"""

MAINLINE = "sph/taitwater/morris"
PLUGIN = "rbc/morris"
# rho0 c0 eta h per type pair: one equation of state per type (as a scene: plasma and cytoplasm), own viscosities
COEFFS = {(1, 1): "1.02 1.5 1.2 2.4", (2, 2): "1.02 1.5 0.8 2.4", (1, 2): "1.02 1.5 1.0 2.1"}


def _write_probe(wd, seed=7):
    rng = np.random.default_rng(seed)
    L, n = 7.0, 343
    pos = rng.uniform(0.0, L, size=(n, 3))
    vel = rng.normal(scale=0.05, size=(n, 3))
    types = np.where(rng.uniform(size=n) < 0.5, 1, 2)
    rho = 1.02 * rng.uniform(0.97, 1.03, size=n)
    lines = ["probe for pair rbc/morris", "", f"{n} atoms", "2 atom types", "",
             f"0 {L} xlo xhi", f"0 {L} ylo yhi", f"0 {L} zlo zhi", "", "Atoms # sph", ""]
    lines += [f"{i + 1} {t} {r:.17g} 0.0 1.0 {x:.17g} {y:.17g} {z:.17g}"
              for i, (t, r, (x, y, z)) in enumerate(zip(types, rho, pos))]
    lines += ["", "Velocities", ""] + [f"{i + 1} {a:.17g} {b:.17g} {c:.17g}" for i, (a, b, c) in enumerate(vel)]
    (wd / "probe.data").write_text("\n".join(lines) + "\n")


def _run(tmp_path, name, style, hybrid, nprocs=1, newton="on"):
    """Final state (sorted by id: x, v, f, rho, drho, esph, desph) and the pair virial of the probe."""
    import re

    wd = tmp_path / name
    wd.mkdir()
    _write_probe(wd)
    if hybrid:  # as a scene: the fluid as one sub-style, the (1, 2) pairs taken away ("none"), another sub-style
        pair = "\n".join([f"pair_style hybrid/overlay {style} lj/cut 1.0",
                          f"pair_coeff 1 1 {style} {COEFFS[(1, 1)]}", f"pair_coeff 2 2 {style} {COEFFS[(2, 2)]}",
                          "pair_coeff 1 2 none", "pair_coeff 1 1 lj/cut 0.001 0.3 0.336"])
    else:
        pair = "\n".join([f"pair_style {style}"] + [f"pair_coeff {i} {j} {c}" for (i, j), c in COEFFS.items()])
    (wd / "in.probe").write_text(PROBE.format(plugin=ensure_plugin(), pair=pair, newton=newton))
    res = run_lammps(wd / "in.probe", wd, np=nprocs, timeout_s=120)
    row = re.findall(r"^\s*12\s+(\S+(?:\s+\S+){5})\s*$", res.log_text(), flags=re.M)[-1].split()
    return np.loadtxt(wd / "final.dump", skiprows=9), np.array([float(v) for v in row])


@pytest.mark.parametrize("hybrid,nprocs,newton", [(False, 1, "on"), (True, 1, "on"), (True, 2, "on"),
                                                  (False, 2, "off")])
def test_rbc_morris_equals_sph_taitwater_morris(tmp_path, hybrid, nprocs, newton):
    ref, vir_ref = _run(tmp_path, "mainline", MAINLINE, hybrid, nprocs, newton)
    got, vir = _run(tmp_path, "plugin", PLUGIN, hybrid, nprocs, newton)
    assert np.array_equal(ref[:, 0], got[:, 0])
    # columns: id x y z vx vy vz fx fy fz rho drho esph desph
    for name, cols in (("x", slice(1, 4)), ("v", slice(4, 7)), ("f", slice(7, 10)), ("rho", slice(10, 11)),
                       ("drho", slice(11, 12)), ("esph", slice(12, 13)), ("desph", slice(13, 14))):
        scale = np.max(np.abs(ref[:, cols]))
        assert scale > 0.0, name  # the probe exercises every term
        assert np.max(np.abs(got[:, cols] - ref[:, cols])) <= 1e-10 * scale, name
    assert np.allclose(vir, vir_ref, rtol=1e-9, atol=1e-12 * np.max(np.abs(vir_ref)))


def test_rbc_morris_moves_the_fluid(tmp_path):
    """The comparison above can fail: the plugin with one pair's viscosity doubled is far outside its tolerance."""
    ref, _ = _run(tmp_path, "mainline", MAINLINE, False)
    saved = dict(COEFFS)
    try:
        COEFFS[(1, 2)] = "1.02 1.5 2.0 2.1"
        wrong, _ = _run(tmp_path, "wrong", PLUGIN, False)
    finally:
        COEFFS.clear()
        COEFFS.update(saved)
    scale = np.max(np.abs(ref[:, 4:7]))
    assert np.max(np.abs(wrong[:, 4:7] - ref[:, 4:7])) > 1e-4 * scale  # >= 1e6 x the equality tolerance
