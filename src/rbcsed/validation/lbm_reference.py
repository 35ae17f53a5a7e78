"""Exact-Stokes reference for frozen geometries: lattice Boltzmann with lbmpy.

This is a *reference*, not a pipeline stage: lbmpy (Bauer et al. 2021, Comput. Phys. Commun. 259:107613; waLBerla
group, FAU Erlangen-Nuernberg) is in the test extra only (``pip install -e '.[test]'``) and imported lazily.

Method (the recipe of shared/reference/EXACT_STOKES.md, re-checked here):

- D3Q19, two-relaxation-time collision (TRT; Ginzburg, Verhaeghe & d'Humieres 2008, Commun. Comput. Phys. 3:427)
  with the symmetric rate omega = 1 and the antisymmetric rate from the "magic" parameter Lambda = 3/16
  (``lbmpy.relaxationrates.relaxation_rate_from_magic_number``), for which halfway bounce-back puts a flat wall
  exactly halfway between the nodes, independent of the viscosity; incompressible equilibrium (He & Luo 1997), Guo
  forcing (Guo, Zheng & Shi 2002, Phys. Rev. E 65:046308), fully periodic box, solid voxels as ``NoSlip`` (halfway
  bounce-back) set by a mask.
- Geometry by voxels: a voxel is solid when its centre lies inside a cell (:func:`voxelise`: the generalised winding
  number of :mod:`rbcsed.core.geometry`, > 1/2 inside, evaluated per cell on the voxels of its bounding box only, the
  cell whole by the minimum image).
- Permeability: with a body force f per node on the fluid nodes, at steady state Darcy's k = nu <u>_box / f
  (:func:`rbcsed.models.darcy.darcy_permeability_um2` in lattice units, rho = 1 so eta = nu), <u>_box =
  (sum of fluid-node velocities) / (all nodes) (the superficial velocity), nu = (1/omega - 1/2) / 3 in lattice
  units; k_um2 = k_lattice dx^2. Inside the fluid a body force is a pressure gradient G = f (no (1 - phi) factor).
- The fluid velocity is Guo's u = (sum_i f_i c_i + f / 2) / rho of the *pre*-collision populations. lbmpy's
  stream-pull-collide kernel leaves the *post*-collision populations in its source array, whose momentum carries
  the full Guo source f (the momentum moment is conserved: its correction factor 1 - 0/2 is 1), and the periodic
  scenario's ``velocity`` getter adds f / 2 to them: it reads u + f at every fluid node. :func:`solve` subtracts f.
  Measured (``tests/test_frozen_cells.py``, plane Poiseuille flow between voxel walls): the getter's profile is the
  exact parabola plus f, in channels of 2-6 voxels and at omega 0.6 and 1; with f subtracted the profile is exact to
  rounding and k no longer depends on omega, as halfway bounce-back with TRT at Lambda = 3/16 must give
  (Ginzburg, Verhaeghe & d'Humieres 2008). The bias is nu f per fluid node, a k error of nu (1 - phi) voxel^2: 1 %
  for the SC sphere at a = 7.4 voxels, 24 / 10 % on a packed phi 0.45 frame at 0.40 / 0.25 um voxels
  (k_lattice 0.4-1).
- Steady state: run in blocks of ``check_every`` steps until <u> changes by less than ``rel_tol`` per block.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from rbcsed.core import units
from rbcsed.core.errors import ParameterError, check_range
from rbcsed.models.darcy import darcy_permeability_um2

MAGIC_NUMBER = 3.0 / 16.0
DEFAULT_OMEGA = 1.0
DEFAULT_FORCE_LATTICE = 1e-6
AXES = ("x", "y", "z")


def _lbmpy():
    try:
        import lbmpy  # noqa: F401
        import pystencils  # noqa: F401
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError("rbcsed.validation.lbm_reference needs lbmpy and pystencils, which are in the test extra: "
                          "pip install -e '.[test]' (make setup does this)") from exc
    import lbmpy

    return lbmpy


def voxelise(cells, n_voxels) -> np.ndarray:
    """Boolean solid mask of frozen cells on a periodic voxel grid.

    Voxel (i, j, k) with centre ((i + 1/2) L_x / n_x, ...) is solid when it lies inside a cell: generalised winding
    number (:func:`rbcsed.core.geometry.winding_number`) > 1/2. Each cell is tested only on the voxels of its
    (periodically wrapped) bounding box, and there only on the voxel centres within its bounding sphere.

    Parameters
    ----------
    cells : rbcsed.validation.frozen_cells.FrozenCells
        Closed, unwrapped cell surfaces (um) in the periodic box ``cells.box_um``.
    n_voxels : int or array_like of int, shape (3,)
        Voxels per box side (n_x, n_y, n_z); one int for all three.

    Returns
    -------
    numpy.ndarray of bool, shape (n_x, n_y, n_z)
        True where the voxel centre is inside a cell.
    """
    from rbcsed.core.geometry import winding_number

    n = np.broadcast_to(np.asarray(n_voxels, dtype=int), (3,))
    box = np.asarray(cells.box_um, dtype=float)
    h = box / n
    solid = np.zeros(tuple(n), dtype=bool)
    for v, t in cells.cells:
        # voxel centres (i + 1/2) h within the cell's extent (< L: at most n per axis, so no index repeats)
        lo = np.ceil(v.min(axis=0) / h - 0.5).astype(int)
        hi = np.floor(v.max(axis=0) / h - 0.5).astype(int)
        idx = [np.arange(lo[d], hi[d] + 1) for d in range(3)]
        g = np.stack(np.meshgrid(*[(i + 0.5) * h[d] for d, i in enumerate(idx)], indexing="ij"), axis=-1)
        pts = g.reshape(-1, 3)
        # cheap rejection by the cell's bounding sphere, then the winding number
        c = v.mean(axis=0)
        r = np.linalg.norm(v - c, axis=1).max()
        near = np.linalg.norm(pts - c, axis=1) <= r
        inside = np.zeros(len(pts), dtype=bool)
        if near.any():
            inside[near] = winding_number(pts[near], v, t) > 0.5
        ii = [np.mod(i, n[d]) for d, i in enumerate(idx)]
        block = inside.reshape(g.shape[:3])
        sub = solid[np.ix_(*ii)]
        solid[np.ix_(*ii)] = sub | block
    return solid


def sphere_mask(n: int, radius_lattice: float) -> np.ndarray:
    """Solid mask of one sphere centred in an n^3 periodic box: a simple cubic (SC) array of spheres.

    A voxel is solid when its centre, at (i + 1/2 - n/2, ...) from the box centre, lies strictly inside the sphere.

    Parameters
    ----------
    n : int
        Voxels per box side.
    radius_lattice : float
        Sphere radius in voxels (lattice units).

    Returns
    -------
    numpy.ndarray of bool, shape (n, n, n)
        True inside the sphere.
    """
    g = np.arange(n) + 0.5 - n / 2.0
    x, y, z = np.meshgrid(g, g, g, indexing="ij")
    return x * x + y * y + z * z < radius_lattice**2


@dataclass(frozen=True)
class LBMResult:
    k_lattice: float
    """k in lattice units (voxel^2)"""
    k_um2: float
    spacing_um: float
    shape: tuple
    phi_voxels: float
    steps: int
    converged: bool
    last_rel_change: float
    mach: float
    wall_s: float
    mlups: float

    def to_json(self) -> dict:
        """The result as a dict ready for :func:`json.dump` (the one serialiser name of the package).

        Returns
        -------
        dict
            One entry per field.
        """
        d = dict(self.__dict__)
        d["shape"] = list(self.shape)
        return d


def _superficial_velocity(sc, solid: np.ndarray, comp: int, force_lattice: float) -> float:
    """<u>_box along ``comp``: the fluid nodes' Guo velocity (the getter's value minus the force, module
    docstring), summed, over all nodes."""
    u = np.asarray(sc.velocity[:, :, :, comp].filled(0.0))
    return float((u.sum() - force_lattice * np.count_nonzero(~solid)) / u.size)


def solve(solid: np.ndarray, *, spacing_um: float, axis: str = "x", omega: float = DEFAULT_OMEGA,
          force_lattice: float = DEFAULT_FORCE_LATTICE, rel_tol: float = 1e-7, check_every: int = 200,
          max_steps: int = 200_000) -> LBMResult:
    """Steady Stokes flow through the periodic voxel geometry ``solid`` driven by a body force, and its permeability.

    Lattice Boltzmann (lbmpy; module docstring): D3Q19, TRT collision (Ginzburg, Verhaeghe & d'Humieres 2008,
    Commun. Comput. Phys. 3:427) with the symmetric rate ``omega`` and the antisymmetric rate from the magic parameter
    Lambda = 3/16, incompressible equilibrium, Guo forcing, halfway bounce-back (``NoSlip``) on the solid voxels, fully
    periodic box. A body force ``force_lattice`` per node along ``axis`` drives the fluid; the run goes on in blocks
    of ``check_every`` steps until the superficial velocity <u>_box changes by less than ``rel_tol`` per block (or
    ``max_steps`` is reached). Darcy's k = nu <u>_box / f (lattice units, rho = 1 so eta = nu,
    :func:`rbcsed.models.darcy.darcy_permeability_um2`), nu = (1/omega - 1/2) / 3, with Guo's velocity of the
    fluid nodes (the scenario's velocity getter minus the force, module docstring).

    Parameters
    ----------
    solid : array_like of bool, shape (n_x, n_y, n_z)
        True = solid voxel; >= 4 voxels per side, not all solid.
    spacing_um : float
        Voxel side dx (um), > 0; only converts k: k_um2 = k_lattice dx^2.
    axis : str, default "x"
        Direction of the body force: "x", "y" or "z".
    omega : float, default DEFAULT_OMEGA
        Symmetric TRT relaxation rate (lattice units), in (0, 2); 1.0 by default.
    force_lattice : float, default DEFAULT_FORCE_LATTICE
        Body force per node f (lattice units, 1e-6 by default).
    rel_tol : float, default 1e-7
        Convergence: relative change of <u>_box per block of ``check_every`` steps.
    check_every : int, default 200
        Steps per block between convergence checks.
    max_steps : int, default 200_000
        Step budget; the run stops at the first block end at or beyond it, converged or not.

    Returns
    -------
    LBMResult
        k in lattice units (voxel^2) and in um^2, the voxel solid fraction, the steps run, whether the run converged
        and its last relative change, the Mach number max |u| sqrt(3), the wall time (s) and the speed (MLUPS).

    Raises
    ------
    ImportError
        If lbmpy or pystencils is not installed (the test extra).
    ParameterError
        If ``axis`` is not x, y or z, ``solid`` is not a 3-d mask of >= 4 voxels per side or is solid everywhere,
        ``omega`` is outside (0, 2), ``spacing_um`` is not > 0, ``force_lattice`` is outside (0, 1e-2] (the
        low-Mach range), ``rel_tol`` is outside (0, 1), ``check_every`` is not an integer >= 1 or ``max_steps`` is
        not an integer >= ``check_every``.
    """
    lbmpy = _lbmpy()
    from lbmpy.boundaries import NoSlip
    from lbmpy.relaxationrates import relaxation_rate_from_magic_number

    if axis not in AXES:
        raise ParameterError("axis", axis, f"must be one of {', '.join(AXES)}")
    solid = np.asarray(solid, dtype=bool)
    if solid.ndim != 3 or min(solid.shape) < 4:
        raise ParameterError("solid", solid.shape, "must be a 3-d mask of >= 4 voxels per side")
    if solid.all():
        raise ParameterError("solid", "all voxels solid", "must leave fluid voxels")
    omega = check_range("omega", omega, 0.0, 2.0, low_inclusive=False, high_inclusive=False)
    spacing_um = check_range("spacing_um", spacing_um, 0.0, None, low_inclusive=False, unit="um")
    force_lattice = check_range("force_lattice", force_lattice, 0.0, 1e-2, low_inclusive=False)
    rel_tol = check_range("rel_tol", rel_tol, 0.0, 1.0, low_inclusive=False, high_inclusive=False)
    if int(check_every) != check_every or check_every < 1:
        raise ParameterError("check_every", check_every, "must be an integer >= 1")
    if int(max_steps) != max_steps or max_steps < check_every:
        raise ParameterError("max_steps", max_steps, f"must be an integer >= check_every = {check_every}")
    check_every, max_steps = int(check_every), int(max_steps)
    comp = AXES.index(axis)
    force = [0.0, 0.0, 0.0]
    force[comp] = float(force_lattice)
    config = lbmpy.LBMConfig(stencil=lbmpy.LBStencil(lbmpy.Stencil.D3Q19), method=lbmpy.Method.TRT,
                             relaxation_rates=[omega, relaxation_rate_from_magic_number(omega, MAGIC_NUMBER)],
                             compressible=False, force_model=lbmpy.ForceModel.GUO, force=tuple(force))
    n = np.array(solid.shape)
    t0 = time.perf_counter()
    sc = lbmpy.create_fully_periodic_flow(np.zeros(tuple(n) + (3,)), lbm_config=config)

    def mask(x, y, z):  # cell centres from -0.5 to n + 0.5 (ghost layers included): floor mod n
        i, j, k = (np.mod(np.floor(c).astype(int), m) for c, m in zip((x, y, z), n))
        return solid[i, j, k]

    sc.boundary_handling.set_boundary(NoSlip(), mask_callback=mask)
    nu = (1.0 / omega - 0.5) / 3.0
    prev, steps, rel, converged = None, 0, math.inf, False
    while steps < max_steps:
        sc.run(check_every)
        steps += check_every
        mean = _superficial_velocity(sc, solid, comp, force_lattice)
        if prev is not None and mean != 0.0:
            rel = abs(mean - prev) / abs(mean)
            if rel < rel_tol:
                converged = True
                break
        prev = mean
    wall = time.perf_counter() - t0
    u_all = np.asarray(sc.velocity[:, :, :, :].filled(0.0)) - np.where(solid, 0.0, 1.0)[..., None] * np.asarray(force)
    k_lat = float(darcy_permeability_um2(mean, nu, force_lattice))  # lattice units: rho = 1, eta = nu
    return LBMResult(k_lattice=k_lat, k_um2=k_lat * spacing_um**2, spacing_um=spacing_um,
                     shape=tuple(int(m) for m in n),
                     phi_voxels=float(solid.mean()), steps=steps, converged=converged, last_rel_change=rel,
                     mach=float(np.sqrt((u_all**2).sum(axis=-1)).max() * math.sqrt(3.0)), wall_s=wall,
                     mlups=float(steps * solid.size / max(wall, 1e-9) / units.LUPS_PER_MLUPS))


def permeability(cells, spacing_um: float, *, axis: str = "z", **kw) -> tuple[LBMResult, float]:
    """Lattice Boltzmann permeability of frozen cells at voxels of about ``spacing_um``.

    The box is cut into n_i = round(L_i / dx) voxels per side (at least 4); the voxel is a cube of side
    (prod L_i / n_i)^(1/3) when the box is not a multiple of dx in every direction. The cells are voxelised
    (:func:`voxelise`) and the flow solved (:func:`solve`) at that voxel side.

    Parameters
    ----------
    cells : rbcsed.validation.frozen_cells.FrozenCells
        Closed, unwrapped cell surfaces (um) in a periodic box.
    spacing_um : float
        Target voxel side dx (um), in [0.02, 2.0].
    axis : str, default "z"
        Flow direction: "x", "y" or "z".
    **kw
        Further keyword arguments of :func:`solve` (``omega``, ``force_lattice``, ``rel_tol``, ``check_every``,
        ``max_steps``).

    Returns
    -------
    tuple of (LBMResult, float)
        The LBM result and the voxelisation wall time (s).

    Raises
    ------
    ParameterError
        If ``spacing_um`` is outside [0.02, 2.0] um, or :func:`solve` refuses its input.
    ImportError
        If lbmpy or pystencils is not installed.
    """
    solid, dx, t_vox = voxels(cells, spacing_um)
    return solve(solid, spacing_um=dx, axis=axis, **kw), t_vox


def voxels(cells, spacing_um: float) -> tuple[np.ndarray, float, float]:
    """The voxel mask of :func:`permeability` (its first half): n_i = round(L_i / dx) voxels per side (at least 4),
    voxelised by :func:`voxelise`. One mask serves every flow axis (``solve(solid, spacing_um=dx, axis=...)``).

    Parameters
    ----------
    cells : rbcsed.validation.frozen_cells.FrozenCells
        Closed, unwrapped cell surfaces (um) in a periodic box.
    spacing_um : float
        Target voxel side dx (um), in [0.02, 2.0].

    Returns
    -------
    tuple of (numpy.ndarray, float, float)
        The solid mask, the voxel side (um; (prod L_i / n_i)^(1/3)) and the voxelisation wall time (s).

    Raises
    ------
    ParameterError
        If ``spacing_um`` is outside [0.02, 2.0] um.
    """
    spacing_um = check_range("spacing_um", spacing_um, 0.02, 2.0, unit="um")
    n = np.maximum(4, np.round(np.asarray(cells.box_um) / spacing_um)).astype(int)
    t0 = time.perf_counter()
    solid = voxelise(cells, n)
    t_vox = time.perf_counter() - t0
    return solid, float(np.prod(np.asarray(cells.box_um) / n) ** (1.0 / 3.0)), t_vox
