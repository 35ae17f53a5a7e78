/* pair_style rbc/morris: see pair_rbc_morris.h for the equations, their sources and what differs from the mainline
   loop. */
#include "pair_rbc_morris.h"

#include "atom.h"
#include "comm.h"
#include "domain.h"
#include "error.h"
#include "force.h"
#include "memory.h"
#include "neigh_list.h"
#include "neighbor.h"
#include "utils.h"

#include <cmath>

using namespace LAMMPS_NS;

static constexpr double LUCY_3D = 315.0 / (4.0 * M_PI);    // F_ij = -LUCY_3D (h - r)^2 / h^7
static constexpr double LUCY_2D = 60.0 / M_PI;             // F_ij = -LUCY_2D (h - r)^2 / h^6

PairRBCMorris::PairRBCMorris(LAMMPS *_lmp) :
    Pair(_lmp), rho0(nullptr), soundspeed(nullptr), B(nullptr), typeset(nullptr), cut(nullptr),
    viscosity(nullptr), kernel_factor(nullptr), visc2(nullptr), nmax_atom(0), ptilde(nullptr), rhoinv(nullptr)
{
  if (atom->esph_flag != 1 || atom->rho_flag != 1 || atom->vest_flag != 1)
    error->all(FLERR, "pair_style rbc/morris needs the atom attributes rho, esph and vest (e.g. atom_style sph)");
  restartinfo = 0;
  single_enable = 0;
  writedata = 0;
}

PairRBCMorris::~PairRBCMorris()
{
  memory->destroy(ptilde);
  memory->destroy(rhoinv);
  if (allocated) {
    memory->destroy(setflag);
    memory->destroy(cutsq);
    memory->destroy(rho0);
    memory->destroy(soundspeed);
    memory->destroy(B);
    memory->destroy(typeset);
    memory->destroy(cut);
    memory->destroy(viscosity);
    memory->destroy(kernel_factor);
    memory->destroy(visc2);
  }
}

void PairRBCMorris::allocate()
{
  allocated = 1;
  const int n = atom->ntypes + 1;
  memory->create(setflag, n, n, "pair:setflag");
  for (int i = 1; i < n; i++)
    for (int j = i; j < n; j++) setflag[i][j] = 0;
  memory->create(cutsq, n, n, "pair:cutsq");
  memory->create(rho0, n, "pair:rho0");
  memory->create(soundspeed, n, "pair:soundspeed");
  memory->create(B, n, "pair:B");
  memory->create(typeset, n, "pair:typeset");
  for (int i = 0; i < n; i++) {
    typeset[i] = 0;
    rho0[i] = soundspeed[i] = B[i] = 0.0;
  }
  memory->create(cut, n, n, "pair:cut");
  memory->create(viscosity, n, n, "pair:viscosity");
  memory->create(kernel_factor, n, n, "pair:kernel_factor");
  memory->create(visc2, n, n, "pair:visc2");
}

void PairRBCMorris::compute(int eflag, int vflag)
{
  ev_init(eflag, vflag);

  const double *const xx = atom->x[0];
  const double *const vv = atom->vest[0];
  double *const ff = atom->f[0];
  const double *const rho = atom->rho;
  double *const drho = atom->drho;
  double *const desph = atom->desph;
  const double *const mass = atom->mass;
  const int *const type = atom->type;
  const int nlocal = atom->nlocal;
  const int nall = nlocal + atom->nghost;
  const int newton_pair = force->newton_pair;

  // P / rho^2 and 1 / rho of every local and ghost atom (ghost rho arrives with the forward communication)
  if (nall > nmax_atom) {
    nmax_atom = atom->nmax > nall ? atom->nmax : nall;
    memory->destroy(ptilde);
    memory->destroy(rhoinv);
    memory->create(ptilde, nmax_atom, "rbc/morris:ptilde");
    memory->create(rhoinv, nmax_atom, "rbc/morris:rhoinv");
  }
  for (int i = 0; i < nall; i++) {
    const int t = type[i];
    if (!typeset[t] || !(rho[i] > 0.0)) {
      ptilde[i] = rhoinv[i] = 0.0;    // not a fluid type of this style: never in its list
      continue;
    }
    const double q = rho[i] / rho0[t];
    const double q3 = q * q * q;
    const double ri = 1.0 / rho[i];
    ptilde[i] = B[t] * (q3 * q3 * q - 1.0) * ri * ri;
    rhoinv[i] = ri;
  }

  const int inum = list->inum;
  const int *const ilist = list->ilist;
  const int *const numneigh = list->numneigh;
  int **const firstneigh = list->firstneigh;

  for (int ii = 0; ii < inum; ii++) {
    const int i = ilist[ii];
    const int itype = type[i];
    const double xi = xx[3 * i], yi = xx[3 * i + 1], zi = xx[3 * i + 2];
    const double vxi = vv[3 * i], vyi = vv[3 * i + 1], vzi = vv[3 * i + 2];
    const double mi = mass[itype], pi = ptilde[i], ri = rhoinv[i];
    const double *const cutsqi = cutsq[itype];
    const double *const hi = cut[itype];
    const double *const kfi = kernel_factor[itype];
    const double *const v2i = visc2[itype];
    const int *const jlist = firstneigh[i];
    const int jnum = numneigh[i];
    double fxi = 0.0, fyi = 0.0, fzi = 0.0, drhoi = 0.0, desphi = 0.0;

    for (int jj = 0; jj < jnum; jj++) {
      const int j = jlist[jj] & NEIGHMASK;
      const int jtype = type[j];
      const double delx = xi - xx[3 * j];
      const double dely = yi - xx[3 * j + 1];
      const double delz = zi - xx[3 * j + 2];
      const double rsq = delx * delx + dely * dely + delz * delz;
      if (rsq >= cutsqi[jtype]) continue;

      const double wd = hi[jtype] - std::sqrt(rsq);
      const double wfd = kfi[jtype] * wd * wd;    // F_ij = (1/r) dW/dr
      const double velx = vxi - vv[3 * j];
      const double vely = vyi - vv[3 * j + 1];
      const double velz = vzi - vv[3 * j + 2];
      const double dot = delx * velx + dely * vely + delz * velz;
      const double mj = mass[jtype];
      const double mmw = mi * mj * wfd;
      const double fpair = -mmw * (pi + ptilde[j]);         // pressure, along x_ij
      const double fvisc = v2i[jtype] * mmw * ri * rhoinv[j];    // Morris viscosity, along v_ij
      const double deltaE = -0.5 * (fpair * dot + fvisc * (velx * velx + vely * vely + velz * velz));
      const double fx = delx * fpair + velx * fvisc;
      const double fy = dely * fpair + vely * fvisc;
      const double fz = delz * fpair + velz * fvisc;

      fxi += fx;
      fyi += fy;
      fzi += fz;
      drhoi += mj * dot * wfd;
      desphi += deltaE;
      if (newton_pair || j < nlocal) {
        ff[3 * j] -= fx;
        ff[3 * j + 1] -= fy;
        ff[3 * j + 2] -= fz;
        drho[j] += mi * dot * wfd;
        desph[j] += deltaE;
      }
      if (evflag) ev_tally(i, j, nlocal, newton_pair, 0.0, 0.0, fpair, delx, dely, delz);
    }
    ff[3 * i] += fxi;
    ff[3 * i + 1] += fyi;
    ff[3 * i + 2] += fzi;
    drho[i] += drhoi;
    desph[i] += desphi;
  }

  if (vflag_fdotr) virial_fdotr_compute();
}

void PairRBCMorris::settings(int narg, char **)
{
  if (narg != 0) error->all(FLERR, "Illegal pair_style rbc/morris command: it takes no arguments");
}

void PairRBCMorris::coeff(int narg, char **arg)
{
  if (narg != 6) error->all(FLERR, "Incorrect args for pair_coeff rbc/morris: expected I J rho0 c0 eta h");
  if (!allocated) allocate();

  int ilo, ihi, jlo, jhi;
  utils::bounds(FLERR, arg[0], 1, atom->ntypes, ilo, ihi, error);
  utils::bounds(FLERR, arg[1], 1, atom->ntypes, jlo, jhi, error);
  const double rho0_one = utils::numeric(FLERR, arg[2], false, lmp);
  const double c0_one = utils::numeric(FLERR, arg[3], false, lmp);
  const double eta_one = utils::numeric(FLERR, arg[4], false, lmp);
  const double h_one = utils::numeric(FLERR, arg[5], false, lmp);
  if (!(rho0_one > 0.0) || !(c0_one > 0.0) || !(eta_one >= 0.0) || !(h_one > 0.0))
    error->all(FLERR, "pair_coeff rbc/morris: need rho0 > 0, c0 > 0, eta >= 0, h > 0 (got {} {} {} {})", rho0_one,
               c0_one, eta_one, h_one);
  const double B_one = c0_one * c0_one * rho0_one / 7.0;

  // the equation of state (rho0, c0) belongs to a type: as in sph/taitwater/morris the I range sets it (the last
  // pair_coeff wins); a type of the J range that has none yet gets it too (never an unset one)
  for (int t = 1; t <= atom->ntypes; t++) {
    const bool in_i = t >= ilo && t <= ihi, in_j = t >= jlo && t <= jhi;
    if (!in_i && !(in_j && !typeset[t])) continue;
    rho0[t] = rho0_one;
    soundspeed[t] = c0_one;
    B[t] = B_one;
    typeset[t] = 1;
  }
  int count = 0;
  for (int i = ilo; i <= ihi; i++)
    for (int j = MAX(jlo, i); j <= jhi; j++) {
      viscosity[i][j] = eta_one;
      cut[i][j] = h_one;
      setflag[i][j] = 1;
      count++;
    }
  if (count == 0) error->all(FLERR, "Incorrect args for pair coefficients (rbc/morris)");
}

void PairRBCMorris::init_style()
{
  neighbor->add_request(this);
}

double PairRBCMorris::init_one(int i, int j)
{
  if (setflag[i][j] == 0) error->all(FLERR, "pair_style rbc/morris: all pair coeffs are not set ({} {})", i, j);
  const double h = cut[i][j];
  if (domain->dimension == 3) kernel_factor[i][j] = -LUCY_3D / std::pow(h, 7.0);
  else kernel_factor[i][j] = -LUCY_2D / std::pow(h, 6.0);
  visc2[i][j] = 2.0 * viscosity[i][j];
  for (double **a : {cut, viscosity, kernel_factor, visc2}) a[j][i] = a[i][j];
  return h;
}

double PairRBCMorris::memory_usage()
{
  return Pair::memory_usage() + 2.0 * nmax_atom * sizeof(double);
}
