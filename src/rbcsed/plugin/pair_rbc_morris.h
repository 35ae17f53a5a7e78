/* pair_style rbc/morris: weakly compressible SPH with the viscosity of Morris, Fox & Zhu (1997), the forces of
   LAMMPS's `sph/taitwater/morris` in a cheaper loop (the bounce-back scenes hold ~2.4x the fluid particles of the
   skin scenes, and this pair was their largest cost).

   For a pair i, j at distance r < h (x_ij = x_i - x_j, v_ij = v_i - v_j with v the SPH velocity estimate vest):
     Lucy (1977) kernel in 3d, W(r) = 105 / (16 pi h^3) (1 + 3 r/h) (1 - r/h)^3, and
       F_ij = (1/r) dW/dr = -315 / (4 pi h^5) (1 - r/h)^2   (2d: W = 5 / (pi h^2) (...), F_ij = -60 / (pi h^4) (1 - r/h)^2)
     Tait equation of state (Monaghan 1994, J. Comput. Phys. 110:399; Batchelor): P = B ((rho/rho0)^7 - 1),
       B = c0^2 rho0 / 7, and p~ = P / rho^2
     momentum (Morris, Fox & Zhu 1997, J. Comput. Phys. 136:214, Eq. 8 for the viscous term, mu_i = mu_j = eta):
       f_i += -m_i m_j (p~_i + p~_j) F_ij x_ij + 2 eta m_i m_j / (rho_i rho_j) F_ij v_ij      (f_j gets the opposite)
     continuity: drho_i/dt += m_j (v_ij . x_ij) F_ij, drho_j/dt += m_i (v_ij . x_ij) F_ij
     thermal energy, as LAMMPS's style (it does not act back on the isothermal Tait fluid):
       desph_i, desph_j += -1/2 [-m_i m_j (p~_i + p~_j) F_ij (v_ij . x_ij) + 2 eta m_i m_j / (rho_i rho_j) F_ij v_ij^2]
     virial: the pressure part only (as LAMMPS's style).

   What makes it cheaper than the mainline loop (same equations, the same results to rounding,
   tests/test_plugin_morris.py): p~ and 1/rho of every local and ghost atom are computed once per step (the
   mainline style divides three times per pair), the sums of atom i stay in registers, and the per-type-pair
   constants (h, -315/(4 pi h^7), 2 eta) are tabulated at init.

     pair_style rbc/morris
     pair_coeff I J rho0 c0 eta h        (as sph/taitwater/morris: density, sound speed, dynamic viscosity, support)
   Needs an atom style with rho, esph and vest (atom_style sph, or hybrid sph ...), integrated by fix sph. */
#ifndef RBCSED_PAIR_RBC_MORRIS_H
#define RBCSED_PAIR_RBC_MORRIS_H

#include "pair.h"

namespace LAMMPS_NS {

class PairRBCMorris : public Pair {
 public:
  PairRBCMorris(class LAMMPS *);
  ~PairRBCMorris() override;
  void compute(int, int) override;
  void settings(int, char **) override;
  void coeff(int, char **) override;
  void init_style() override;
  double init_one(int, int) override;
  double memory_usage() override;

 protected:
  double *rho0, *soundspeed, *B;     // per type (the I range of pair_coeff sets them, as sph/taitwater/morris)
  int *typeset;                      // per type: 1 if some pair_coeff gave it rho0 and B
  double **cut, **viscosity;         // per type pair, as given
  double **kernel_factor, **visc2;   // per type pair: -315/(4 pi h^7) (3d) or -60/(pi h^6) (2d), and 2 eta
  int nmax_atom;
  double *ptilde, *rhoinv;           // per local + ghost atom, every step: P / rho^2 and 1 / rho

  void allocate();
};

}    // namespace LAMMPS_NS

#endif
