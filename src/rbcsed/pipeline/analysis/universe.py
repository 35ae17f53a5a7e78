"""Opening a scene's membrane trajectory as an MDAnalysis Universe (and writing small ones for tests).

A scene (:mod:`rbcsed.pipeline.scene`) writes a membrane-only LAMMPS DATA file (the topology: one atom per membrane
vertex, molecule ID = cell ID) and a DCD trajectory of the same atoms. MDAnalysis reads the DATA file with an
explicit ``atom_style`` (the column order of its Atoms section); the LAMMPS reader stores the molecule ID as the
residue ID, so ``atoms.resids`` is the cell of each vertex. Lengths stay in the scene's units (um for
``units micro``): MDAnalysis calls them Angstrom but never converts them. DCD time stamps are meaningless in micro
units (LAMMPS_NOTES); times come from the run's own records.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rbcsed.core.errors import ParameterError

DEFAULT_ATOM_STYLE = "id resid type x y z"
"""Atoms-section columns of a membrane-only data file in LAMMPS ``atom_style molecular`` (id mol type x y z)."""


def open_scene(topology, trajectory=None, atom_style: str = DEFAULT_ATOM_STYLE, **kwargs):
    """``MDAnalysis.Universe`` of a scene.

    ``topology`` a LAMMPS DATA file (``.data``/``.lmp``/``.dat``: read with ``format="DATA"`` and ``atom_style``) or
    any topology MDAnalysis knows; ``trajectory`` a DCD (or None: the topology's coordinates as a single frame).
    The suffix ``.lammps`` is read as DATA too.

    Parameters
    ----------
    topology : str or pathlib.Path
        The topology file.
    trajectory : str or pathlib.Path or None, optional
        The trajectory file; default None.
    atom_style : str, optional
        Atoms-section columns of a DATA file; default :data:`DEFAULT_ATOM_STYLE` (``id resid type x y z``).
    **kwargs
        Further arguments of ``MDAnalysis.Universe`` (they win over ``topology_format`` and ``atom_style``).

    Returns
    -------
    MDAnalysis.Universe
        The scene; lengths in the scene's units (um), ``atoms.resids`` the cell of each vertex.

    Raises
    ------
    ParameterError
        ``topology`` or ``trajectory`` is not an existing file.
    """
    import MDAnalysis as mda

    topology = Path(topology)
    if not topology.is_file():
        raise ParameterError("topology", str(topology), "must be an existing file")
    if trajectory is not None and not Path(trajectory).is_file():
        raise ParameterError("trajectory", str(trajectory), "must be an existing file")
    if topology.suffix.lower() in (".data", ".lmp", ".dat", ".lammps"):
        kwargs.setdefault("topology_format", "DATA")
        kwargs.setdefault("atom_style", atom_style)
    args = [str(topology)] + ([str(trajectory)] if trajectory is not None else [])
    return mda.Universe(*args, **kwargs)


def write_scene(data_path, dcd_path, frames, cell_ids, box, bonds=None) -> None:
    """Write a membrane-only scene with MDAnalysis's writers.

    A LAMMPS DATA file (Atoms ``id mol type x y z``, molecule = cell) with the first frame, and a DCD of all
    ``frames`` (array (n_frames, N, 3)). ``box`` is (3,) edge lengths, or (n_frames, 3) for a box per frame;
    ``bonds`` (m, 2) 0-based atom index pairs (the mesh edges, as a scene's topology has them) or None. Used to build
    constructed test scenes.

    Parameters
    ----------
    data_path : str or pathlib.Path
        The DATA file to write.
    dcd_path : str or pathlib.Path
        The DCD file to write.
    frames : array_like
        Positions, shape (n_frames, N, 3) or (N, 3) for one frame, um (stored as float32).
    cell_ids : array_like of int
        Cell (molecule ID) of each atom, shape (N,).
    box : array_like
        Edge lengths, um: (3,) for every frame or (n_frames, 3); the box is orthorhombic.
    bonds : array_like or None, optional
        Mesh edges as 0-based atom index pairs, shape (m, 2); default None: no bonds.
    """
    import MDAnalysis as mda
    from MDAnalysis.coordinates.DCD import DCDWriter
    from MDAnalysis.coordinates.LAMMPS import DATAWriter

    frames = np.asarray(frames, dtype=np.float32)
    if frames.ndim == 2:
        frames = frames[None]
    n_frames, n_atoms, _ = frames.shape
    cells = np.asarray(cell_ids, dtype=int)
    boxes = np.broadcast_to(np.asarray(box, dtype=float), (n_frames, 3))
    _, resindex = np.unique(cells, return_inverse=True)
    u = mda.Universe.empty(n_atoms, n_residues=int(resindex.max()) + 1, atom_resindex=resindex, trajectory=True)
    u.add_TopologyAttr("type", ["1"] * n_atoms)
    u.add_TopologyAttr("mass", np.ones(n_atoms))
    u.add_TopologyAttr("resid", np.unique(cells))
    for attr in ("angles", "dihedrals", "impropers"):
        u.add_TopologyAttr(attr, [])
    if bonds is None or len(bonds) == 0:
        u.add_TopologyAttr("bonds", [])
    else:
        pairs = [tuple(map(int, b)) for b in np.asarray(bonds)]
        u.add_TopologyAttr("bonds", [])
        u.add_bonds(pairs, types=["1"] * len(pairs))  # one numerical bond type (the DATA writer needs one)
    u.atoms.positions = frames[0]
    u.dimensions = np.r_[boxes[0], 90.0, 90.0, 90.0]
    u.trajectory.ts.data["molecule_tag"] = cells
    DATAWriter(str(data_path)).write(u.atoms)
    with DCDWriter(str(dcd_path), n_atoms) as w:
        for k in range(n_frames):
            u.atoms.positions = frames[k]
            u.dimensions = np.r_[boxes[k], 90.0, 90.0, 90.0]
            w.write(u.atoms)
