/* fix ID group rbc/areavolume A0 A0 V0 V0 ka KA kd KD kv KV [local_area A0j | local_area_file F] [angletype T]
   [maxdrift D]

   Per-cell area and volume constraints of a triangulated RBC membrane (Fedosov, Caswell, Karniadakis 2010,
   Biophys. J. 98:2215, Eq. 5):
     U = sum_cells [ ka (A - A0)^2 / (2 A0) + kv (V - V0)^2 / (2 V0) ] + sum_triangles kd (Aj - Aj0)^2 / (2 Aj0)
   A cell is a molecule ID; its triangles are the angles (i, j, k) of the data file, ordered so that
   (xj - xi) x (xk - xi) points outward (angle_style zero holds them as topology only). Aj0 = A0 / Nt unless
   local_area is given, or per angle type from local_area_file (lines "type area": stress-free local areas). The volume of a cell is sum_t (1/6) d1 . (d2 x d3), d = x - c (minimum image), with c a
   reference point inside the cell: the mean first-vertex position of its triangles at the previous evaluation
   (V of a closed surface does not depend on c, so this is exact and periodic-image safe).

   Parallel scheme: each rank loops over the triangles it owns (neighbor->anglelist with newton_bond on), sums
   per-cell area and volume, one MPI_Allreduce gives every rank the per-cell totals, then each rank adds the forces
   of its own triangles to local and ghost atoms in pre_reverse(), before LAMMPS's reverse communication sums ghost
   forces onto their owners. Energy reaches thermo with `fix_modify ID energy yes`; the virial by default.

   Global vector (9): E_area_global, E_area_local, E_volume, total area, total volume, max |A/A0-1|, max |V/V0-1|,
   seconds spent in this fix, seconds spent in bond_style rbc/wlcpow. */
#ifndef RBCSED_FIX_RBC_AREAVOLUME_H
#define RBCSED_FIX_RBC_AREAVOLUME_H

#include "fix.h"

#include <string>

namespace LAMMPS_NS {

class FixRBCAreaVolume : public Fix {
 public:
  FixRBCAreaVolume(class LAMMPS *, int, char **);
  ~FixRBCAreaVolume() override;
  int setmask() override;
  void init() override;
  void setup(int) override;
  void setup_pre_reverse(int, int) override;
  void min_setup(int) override;
  void pre_reverse(int, int) override;
  void min_pre_reverse(int, int) override;
  double compute_scalar() override;
  double compute_vector(int) override;

 protected:
  double A0, V0, ka, kd, kv, local_area, maxdrift;
  int angletype;
  int ncell;             // largest molecule ID (cells are 1..ncell)
  double *cellbuf;       // per cell: A, V, sum x, sum y, sum z, count (6 per cell), reduced
  double *cellbuf_mine;  // this rank's contributions
  double *center;        // per cell centre used as volume reference (3 per cell)
  double *ntri;          // per cell number of triangles
  double e_area_global, e_area_local_mine, e_volume, area_total, volume_total, dev_area, dev_volume;
  int have_center;
  int maxtri, ntri_mine;  // owned triangles of this evaluation
  double *trigeom;       // per owned triangle: d1, x2 - x1, x3 - x1 (minimum image), twice its area
  int *triinfo;          // per owned triangle: local atom indices (3) and cell
  double *cellcoef;      // per cell: dU/dA (global), dU/dV, Aj0, 1/Aj0
  double *type_area;     // per angle type: Aj0 from local_area_file (stress-free), or null
  std::string area_file;

  void allocate_cells();
  void read_type_areas(const char *file);
  void count_triangles();
  void reduce_centers();
  void evaluate(int vflag);
  int triangle(int n, int &cell) const;
};

}    // namespace LAMMPS_NS

#endif
