"""A general, vectorised writer of LAMMPS data files (``read_data``).

One :class:`LammpsData` holds atoms (types, masses, molecule IDs, image flags, optional velocities and the SPH
columns of ``atom_style hybrid sph molecular``) and topology (bonds, angles, dihedrals, each with a type per
entry), plus optional per-type coefficient sections. It is meant for whole scenes: many cells + fluid, built by
concatenating numpy arrays, written with one ``np.savetxt`` per section.

Atom-line columns follow the LAMMPS ``read_data`` manual (section "Atoms", one format per atom style):

=========================  ===========================================================
``atomic``                 ``id type x y z``
``bond``/``angle``/``molecular``  ``id mol type x y z``
``hybrid sph molecular``   ``id type x y z rho esph cv mol`` (sub-style order: sph, then molecular)
=========================  ===========================================================

image flags ``ix iy iz`` are appended when given. Python indices are 0-based; LAMMPS IDs are index + 1.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

ATOM_STYLES = ("atomic", "bond", "angle", "molecular", "hybrid sph molecular")


@dataclass
class Topology:
    """Entries (n, k) of 0-based atom indices and their 1-based types (n,)."""

    atoms: np.ndarray
    types: np.ndarray

    def __post_init__(self):
        self.atoms = np.asarray(self.atoms, dtype=np.int64)
        self.types = np.broadcast_to(np.asarray(self.types, dtype=np.int64), (len(self.atoms),)).copy()

    def __len__(self) -> int:
        return len(self.atoms)


@dataclass
class LammpsData:
    """Everything ``read_data`` needs. Units are those of the LAMMPS input (e.g. ``units micro``)."""

    box: np.ndarray  # [[xlo, xhi], [ylo, yhi], [zlo, zhi]]
    positions: np.ndarray  # (n, 3)
    types: np.ndarray  # (n,) 1-based atom types
    masses: np.ndarray  # (n_atom_types,) mass per type
    atom_style: str = "molecular"
    molecule_ids: np.ndarray | None = None  # (n,), 0 = no molecule
    image: np.ndarray | None = None  # (n, 3) integer image flags
    velocities: np.ndarray | None = None  # (n, 3)
    sph_rho: np.ndarray | None = None  # (n,) for hybrid sph molecular
    sph_esph: np.ndarray | None = None
    sph_cv: np.ndarray | None = None
    bonds: Topology | None = None
    angles: Topology | None = None
    dihedrals: Topology | None = None
    n_bond_types: int | None = None  # default: max type used
    n_angle_types: int | None = None
    n_dihedral_types: int | None = None
    bond_coeffs: np.ndarray | None = None  # (n_bond_types, k) written as "Bond Coeffs"
    title: str = "LAMMPS data file written by rbcsed"
    extra_header: list = field(default_factory=list)

    def __post_init__(self):
        if self.atom_style not in ATOM_STYLES:
            raise ValueError(f"atom_style {self.atom_style!r} is not one of {ATOM_STYLES}")
        self.positions = np.asarray(self.positions, dtype=float)
        n = len(self.positions)
        self.types = np.broadcast_to(np.asarray(self.types, dtype=np.int64), (n,)).copy()
        self.masses = np.atleast_1d(np.asarray(self.masses, dtype=float))
        if self.types.min() < 1 or self.types.max() > len(self.masses):
            raise ValueError(f"atom types must lie in 1..{len(self.masses)} (one mass per type)")
        if self.atom_style != "atomic":
            mol = np.zeros(n, dtype=np.int64) if self.molecule_ids is None else self.molecule_ids
            self.molecule_ids = np.broadcast_to(np.asarray(mol, dtype=np.int64), (n,)).copy()
        if self.atom_style == "hybrid sph molecular":
            for name in ("sph_rho", "sph_esph", "sph_cv"):
                val = getattr(self, name)
                setattr(self, name, np.broadcast_to(np.asarray(0.0 if val is None else val, float), (n,)).copy())
        if self.atom_style in ("atomic",) and any(t is not None for t in (self.bonds, self.angles, self.dihedrals)):
            raise ValueError("atom_style atomic cannot hold bonds, angles or dihedrals")

    @property
    def n_atoms(self) -> int:
        """Number of atoms."""
        return len(self.positions)

    def _ntypes(self, topo: Topology | None, explicit: int | None) -> int:
        if explicit is not None:
            return int(explicit)
        return int(topo.types.max()) if topo is not None and len(topo) else 0

    def _atom_columns(self):
        ids = np.arange(1, self.n_atoms + 1)
        x = self.positions
        if self.atom_style == "atomic":
            cols, fmt = [ids, self.types, x[:, 0], x[:, 1], x[:, 2]], ["%d", "%d"] + ["%.17g"] * 3
        elif self.atom_style == "hybrid sph molecular":
            cols = [ids, self.types, x[:, 0], x[:, 1], x[:, 2], self.sph_rho, self.sph_esph, self.sph_cv,
                    self.molecule_ids]
            fmt = ["%d", "%d"] + ["%.17g"] * 6 + ["%d"]
        else:
            cols, fmt = [ids, self.molecule_ids, self.types, x[:, 0], x[:, 1], x[:, 2]], ["%d"] * 3 + ["%.17g"] * 3
        if self.image is not None:
            img = np.asarray(self.image, dtype=np.int64)
            cols += [img[:, 0], img[:, 1], img[:, 2]]
            fmt += ["%d"] * 3
        return np.column_stack(cols), fmt

    def write(self, path: str | Path) -> Path:
        """Write the data file to ``path`` (atomically: a temporary name, then renamed).

        The parent folder is created if missing. Type counts not given explicitly are the largest type used;
        topology counts and sections are left out for ``atom_style atomic``.

        Parameters
        ----------
        path : str or pathlib.Path
            The data file; the temporary file is ``path`` + ``.tmp`` in the same folder.

        Returns
        -------
        pathlib.Path
            ``path``.
        """
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + ".tmp")
        nbt = self._ntypes(self.bonds, self.n_bond_types)
        nat = self._ntypes(self.angles, self.n_angle_types)
        ndt = self._ntypes(self.dihedrals, self.n_dihedral_types)
        with open(tmp, "w") as fh:
            fh.write(f"{self.title}\n\n{self.n_atoms} atoms\n{len(self.masses)} atom types\n")
            if self.atom_style != "atomic":
                for n, topo, name in ((nbt, self.bonds, "bond"), (nat, self.angles, "angle"),
                                      (ndt, self.dihedrals, "dihedral")):
                    if n or topo is not None:
                        fh.write(f"{len(topo) if topo is not None else 0} {name}s\n{n} {name} types\n")
            for line in self.extra_header:
                fh.write(line.rstrip() + "\n")
            b = np.asarray(self.box, float).tolist()
            fh.write(f"\n{b[0][0]!r} {b[0][1]!r} xlo xhi\n{b[1][0]!r} {b[1][1]!r} ylo yhi\n"
                     f"{b[2][0]!r} {b[2][1]!r} zlo zhi\n")
            fh.write("\nMasses\n\n")
            np.savetxt(fh, np.column_stack([np.arange(1, len(self.masses) + 1), self.masses]), fmt=["%d", "%.17g"])
            if self.bond_coeffs is not None:
                fh.write("\nBond Coeffs\n\n")
                bc = np.atleast_2d(np.asarray(self.bond_coeffs, float))
                np.savetxt(fh, np.column_stack([np.arange(1, len(bc) + 1), bc]),
                           fmt=["%d"] + ["%.17g"] * bc.shape[1])
            style_comment = "" if self.atom_style == "atomic" else f" # {self.atom_style}"
            fh.write(f"\nAtoms{style_comment}\n\n")
            cols, fmt = self._atom_columns()
            np.savetxt(fh, cols, fmt=fmt)
            if self.velocities is not None:
                fh.write("\nVelocities\n\n")
                v = np.asarray(self.velocities, float)
                np.savetxt(fh, np.column_stack([np.arange(1, self.n_atoms + 1), v]), fmt=["%d"] + ["%.17g"] * 3)
            for topo, name in ((self.bonds, "Bonds"), (self.angles, "Angles"), (self.dihedrals, "Dihedrals")):
                if topo is not None and len(topo):
                    fh.write(f"\n{name}\n\n")
                    arr = np.column_stack([np.arange(1, len(topo) + 1), topo.types, topo.atoms + 1])
                    np.savetxt(fh, arr, fmt="%d")
        tmp.replace(path)
        return path
