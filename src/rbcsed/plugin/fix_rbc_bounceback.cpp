/* fix rbc/bounceback: see fix_rbc_bounceback.h for the method, its sources and the parallel scheme. */
#include "fix_rbc_bounceback.h"

#include "atom.h"
#include "comm.h"
#include "domain.h"
#include "error.h"
#include "force.h"
#include "memory.h"
#include "neighbor.h"
#include "update.h"
#include "utils.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <mpi.h>

using namespace LAMMPS_NS;
using namespace FixConst;

namespace {

constexpr double BARY_TOL = 1e-9;    // a triangle's edges belong to both neighbours: tiny overlap, no gap
constexpr int BISECTION_STEPS = 60;  // s in [0, 1] to ~1e-18: the root to rounding
constexpr double MAX_BINS = 2.0e6;
constexpr double GRID_BIN_PER_BOX = 1.0;  // grid bin edge / mean dilated image box edge
constexpr int MAX_PASSES = 8;        // bounces per particle and step; the last one stops the particle at the surface

inline void sub3(const double *a, const double *b, double *c)
{
  c[0] = a[0] - b[0];
  c[1] = a[1] - b[1];
  c[2] = a[2] - b[2];
}
inline void cross3(const double *a, const double *b, double *c)
{
  c[0] = a[1] * b[2] - a[2] * b[1];
  c[1] = a[2] * b[0] - a[0] * b[2];
  c[2] = a[0] * b[1] - a[1] * b[0];
}
inline double dot3(const double *a, const double *b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

/* The coplanarity cubic f(s) = c0 + c1 s + c2 s^2 + c3 s^3 of a particle and a linearly moving triangle, in
   coordinates relative to vertex a at the start of the step: e1 = b - a, e2 = c - a, q = p - a, each X(s) = X0 + s dX.
   f(s) = (e1(s) x e2(s)) . q(s). */
struct Crossing {
  double e1o[3], e2o[3], qo[3], de1[3], de2[3], dq[3];
  double c[4];

  void coefficients()
  {
    double a0[3], a1[3], a1b[3], a2[3];
    cross3(e1o, e2o, a0);
    cross3(e1o, de2, a1);
    cross3(de1, e2o, a1b);
    a1[0] += a1b[0];
    a1[1] += a1b[1];
    a1[2] += a1b[2];
    cross3(de1, de2, a2);
    c[0] = dot3(a0, qo);
    c[1] = dot3(a0, dq) + dot3(a1, qo);
    c[2] = dot3(a1, dq) + dot3(a2, qo);
    c[3] = dot3(a2, dq);
  }
  double f(double s) const { return ((c[3] * s + c[2]) * s + c[1]) * s + c[0]; }

  /* barycentric coordinates of the particle's projection on the triangle at fraction s */
  void barycentric(double s, double *w) const
  {
    double e1[3], e2[3], q[3];
    for (int k = 0; k < 3; k++) {
      e1[k] = e1o[k] + s * de1[k];
      e2[k] = e2o[k] + s * de2[k];
      q[k] = qo[k] + s * dq[k];
    }
    const double d11 = dot3(e1, e1), d12 = dot3(e1, e2), d22 = dot3(e2, e2);
    const double dq1 = dot3(q, e1), dq2 = dot3(q, e2);
    const double det = d11 * d22 - d12 * d12;
    if (!(det > 0.0)) {  // degenerate (zero-area) triangle: no crossing
      w[0] = w[1] = w[2] = -1.0;
      return;
    }
    w[1] = (d22 * dq1 - d12 * dq2) / det;
    w[2] = (d11 * dq2 - d12 * dq1) / det;
    w[0] = 1.0 - w[1] - w[2];
  }

  /* earliest s in [s0, 1] where f changes sign and the particle is inside the triangle; -1 if none.
     The cubic is split at the roots of f' into monotone pieces; each piece with a sign change has one root,
     found by bisection. */
  double earliest_inside(double s0, double *w) const
  {
    double brk[4];
    int nb = 0;
    brk[nb++] = s0;
    // f'(s) = c1 + 2 c2 s + 3 c3 s^2
    const double qa = 3.0 * c[3], qb = 2.0 * c[2], qc = c[1];
    double r[2];
    int nr = 0;
    if (qa != 0.0) {
      const double disc = qb * qb - 4.0 * qa * qc;
      if (disc > 0.0) {
        const double sq = std::sqrt(disc);
        const double t = -0.5 * (qb + (qb >= 0.0 ? sq : -sq));
        r[nr++] = t / qa;
        if (t != 0.0) r[nr++] = qc / t;
      }
    } else if (qb != 0.0) {
      r[nr++] = -qc / qb;
    }
    if (nr == 2 && r[0] > r[1]) std::swap(r[0], r[1]);
    for (int k = 0; k < nr; k++)
      if (r[k] > s0 && r[k] < 1.0) brk[nb++] = r[k];
    brk[nb++] = 1.0;
    for (int k = 0; k + 1 < nb; k++) {
      double lo = brk[k], hi = brk[k + 1];
      double flo = f(lo), fhi = f(hi);
      if (flo == 0.0 || !(flo * fhi <= 0.0)) continue;
      for (int it = 0; it < BISECTION_STEPS && hi - lo > 1e-15; it++) {
        const double mid = 0.5 * (lo + hi);
        const double fm = f(mid);
        if ((fm < 0.0) == (flo < 0.0)) {
          lo = mid;
          flo = fm;
        } else
          hi = mid;
      }
      const double s = hi;
      barycentric(s, w);
      if (w[0] >= -BARY_TOL && w[1] >= -BARY_TOL && w[2] >= -BARY_TOL) return s;
    }
    return -1.0;
  }
};

/* the coplanarity cubic of particle i (path x - (1 - s) dt v) and the triangle of vertices jv (paths likewise,
   scaled by vscale: 0 for frozen vertices) */
void crossing_of(double **x, double **v, const int *jv, int i, double dt, double vscale, Crossing &cr)
{
  double d[3][3], xo[3][3];
  for (int a = 0; a < 3; a++)
    for (int k = 0; k < 3; k++) {
      d[a][k] = vscale * dt * v[jv[a]][k];
      xo[a][k] = x[jv[a]][k] - d[a][k];
    }
  for (int k = 0; k < 3; k++) {
    const double dp = dt * v[i][k];
    cr.de1[k] = d[1][k] - d[0][k];
    cr.de2[k] = d[2][k] - d[0][k];
    cr.e1o[k] = xo[1][k] - xo[0][k];
    cr.e2o[k] = xo[2][k] - xo[0][k];
    cr.dq[k] = dp - d[0][k];
    cr.qo[k] = (x[i][k] - dp) - xo[0][k];  // p0 - a0
  }
  cr.coefficients();
}

}    // namespace

FixRBCBounceBack::FixRBCBounceBack(LAMMPS *_lmp, int narg, char **arg) :
    Fix(_lmp, narg, arg), angletype(0), frozen(0), correct_position(1), eps(1e-5), ntri_global(0), nmax_dv(0),
    nmax_hit(0), nmax_flag(0), dv(nullptr), changed(nullptr), hit_s(nullptr), hit_w(nullptr), hit_j(nullptr),
    s_lo(nullptr), last_img(nullptr), hit_img(nullptr), step_collisions(0.0), total_collisions(0.0),
    total_rescues(0.0), total_unresolved(0.0), mine_step(0.0), mine_collisions(0.0), mine_rescues(0.0),
    mine_unresolved(0.0), reduced_step(-1), img_built(-1), img_nall(-1), reuse(0), stamp_counter(0)
{
  int iarg = 3;
  while (iarg < narg) {
    if (iarg + 1 >= narg) error->all(FLERR, "fix rbc/bounceback: keyword {} needs a value", arg[iarg]);
    const char *key = arg[iarg], *val = arg[iarg + 1];
    if (strcmp(key, "angletype") == 0) {
      angletype = utils::inumeric(FLERR, val, false, lmp);
      if (angletype < 0) error->all(FLERR, "fix rbc/bounceback: angletype {} must be >= 0 (0: all)", angletype);
    } else if (strcmp(key, "vertices") == 0) {
      if (strcmp(val, "moving") == 0) frozen = 0;
      else if (strcmp(val, "frozen") == 0) frozen = 1;
      else error->all(FLERR, "fix rbc/bounceback: vertices {} must be moving or frozen", val);
    } else if (strcmp(key, "position") == 0) {
      correct_position = utils::logical(FLERR, val, false, lmp);
    } else if (strcmp(key, "eps") == 0) {
      eps = utils::numeric(FLERR, val, false, lmp);
      if (!(eps > 0.0)) error->all(FLERR, "fix rbc/bounceback: eps {} must be > 0 (distance units)", eps);
    } else
      error->all(FLERR, "fix rbc/bounceback: unknown keyword {}", key);
    iarg += 2;
  }
  for (int k = 0; k < 3; k++) impulse_total[k] = mine_impulse[k] = 0.0;
  vector_flag = 1;
  size_vector = 7;
  global_freq = 1;
  extvector = 0;
  comm_forward = 11;  // sparse: a count, then (offset, x, v, vest) per changed atom: <= 1 + 10 n <= 11 n
  comm_reverse = 5;   // sparse: a count, then (offset, dv) per changed ghost: <= 1 + 4 n <= 5 n
}

FixRBCBounceBack::~FixRBCBounceBack()
{
  memory->destroy(dv);
  memory->destroy(changed);
  memory->destroy(hit_s);
  memory->destroy(hit_w);
  memory->destroy(hit_j);
  memory->destroy(s_lo);
  memory->destroy(last_img);
  memory->destroy(hit_img);
}

int FixRBCBounceBack::setmask()
{
  return PRE_FORCE;
}

void FixRBCBounceBack::init()
{
  if (!atom->molecular) error->all(FLERR, "fix rbc/bounceback needs a molecular atom style (triangles are angles)");
  if (!force->newton_bond) error->all(FLERR, "fix rbc/bounceback needs newton_bond on (`newton on`)");
  if (!comm->ghost_velocity)
    error->all(FLERR, "fix rbc/bounceback needs ghost velocities: comm_modify vel yes");
  if (atom->map_style == Atom::MAP_NONE) error->all(FLERR, "fix rbc/bounceback needs an atom map");
  // the images, grid and pair lists are kept between neighbour builds only if no atom moves more than skin/2
  // between two builds (else they are rebuilt every step)
  reuse = (neighbor->every == 1 && neighbor->delay == 0 && neighbor->dist_check && !neighbor->build_once) ? 1 : 0;
  img_built = -1;
}

void FixRBCBounceBack::setup(int)
{
  gather_triangles();
  // the lists from the positions of the set-up's neighbour build (no sweep: no step has been made since)
  img_built = -1;
  if (reuse) rebuild(0.0);
}

/* every rank gets the vertex tags of all triangles (each angle is stored once, by the owner of its atom 2), sorted
   by the tag of the first vertex, with a CSR index by that tag */
void FixRBCBounceBack::gather_triangles()
{
  std::vector<tagint> mine;
  for (int i = 0; i < atom->nlocal; i++)
    for (int m = 0; m < atom->num_angle[i]; m++) {
      const int t = atom->angle_type[i][m];
      if (t <= 0 || (angletype > 0 && t != angletype)) continue;
      mine.push_back(atom->angle_atom1[i][m]);
      mine.push_back(atom->angle_atom2[i][m]);
      mine.push_back(atom->angle_atom3[i][m]);
    }
  int nmine = (int) mine.size(), nprocs = comm->nprocs;
  std::vector<int> counts(nprocs), displs(nprocs);
  MPI_Allgather(&nmine, 1, MPI_INT, counts.data(), 1, MPI_INT, world);
  int total = 0;
  for (int p = 0; p < nprocs; p++) {
    displs[p] = total;
    total += counts[p];
  }
  std::vector<tagint> all(total);
  MPI_Allgatherv(mine.data(), nmine, MPI_LMP_TAGINT, all.data(), counts.data(), displs.data(), MPI_LMP_TAGINT,
                 world);
  ntri_global = total / 3;
  if (ntri_global == 0) error->all(FLERR, "fix rbc/bounceback: no triangle (angle) found");
  const tagint maxtag = atom->map_tag_max;
  tri_first.assign(maxtag + 2, 0);
  for (int t = 0; t < ntri_global; t++) {
    const tagint a = all[3 * t];
    if (a < 1 || a > maxtag) error->all(FLERR, "fix rbc/bounceback: triangle vertex tag {} out of range", a);
    tri_first[a + 1]++;
  }
  for (tagint k = 0; k <= maxtag; k++) tri_first[k + 1] += tri_first[k];
  tri_tags.assign(total, 0);
  std::vector<int> fill(tri_first.begin(), tri_first.end() - 1);
  for (int t = 0; t < ntri_global; t++) {
    const int at = fill[all[3 * t]]++;
    for (int k = 0; k < 3; k++) tri_tags[3 * at + k] = all[3 * t + k];
  }
}

void FixRBCBounceBack::grow_arrays()
{
  const int nall = atom->nlocal + atom->nghost;
  if (nall > nmax_dv) {
    nmax_dv = atom->nmax > nall ? atom->nmax : nall;
    memory->destroy(dv);
    memory->destroy(changed);
    memory->create(dv, nmax_dv, 3, "rbc/bounceback:dv");
    memory->create(changed, nmax_dv, "rbc/bounceback:changed");
  }
  if (atom->nlocal > nmax_hit) {
    nmax_hit = atom->nmax > atom->nlocal ? atom->nmax : atom->nlocal;
    memory->destroy(hit_s);
    memory->destroy(hit_w);
    memory->destroy(hit_j);
    memory->destroy(s_lo);
    memory->destroy(last_img);
    memory->destroy(hit_img);
    memory->create(s_lo, nmax_hit, "rbc/bounceback:s_lo");
    memory->create(last_img, nmax_hit, "rbc/bounceback:last_img");
    memory->create(hit_img, nmax_hit, "rbc/bounceback:hit_img");
    memory->create(hit_s, nmax_hit, "rbc/bounceback:hit_s");
    memory->create(hit_w, 4 * nmax_hit, "rbc/bounceback:hit_w");
    memory->create(hit_j, 3 * nmax_hit, "rbc/bounceback:hit_j");
  }
}

/* the triangle images on this rank: every local/ghost copy of a triangle's first vertex, with the closest images
   of the other two (an image is dropped if a vertex has no copy near the others: not whole on this rank) */
void FixRBCBounceBack::build_images()
{
  double **x = atom->x;
  const tagint *tag = atom->tag;
  const int nall = atom->nlocal + atom->nghost;
  const double *half = domain->prd_half;
  const int *periodic = domain->periodicity;
  const tagint maxtag = (tagint) tri_first.size() - 2;
  img.clear();
  for (int i = 0; i < nall; i++) {
    const tagint ti = tag[i];
    if (ti < 1 || ti > maxtag) continue;
    for (int t = tri_first[ti]; t < tri_first[ti + 1]; t++) {
      const int m2 = atom->map(tri_tags[3 * t + 1]), m3 = atom->map(tri_tags[3 * t + 2]);
      if (m2 < 0 || m3 < 0) continue;
      const int jv[3] = {i, domain->closest_image(i, m2), domain->closest_image(i, m3)};
      bool whole = true;
      for (int k = 0; k < 3 && whole; k++) {
        const double lo = std::min(x[jv[0]][k], std::min(x[jv[1]][k], x[jv[2]][k]));
        const double hi = std::max(x[jv[0]][k], std::max(x[jv[1]][k], x[jv[2]][k]));
        // a missing image shows as an "edge" longer than half the box: the triangle is not whole here
        if (periodic[k] && hi - lo > half[k]) whole = false;
      }
      if (whole) img.insert(img.end(), jv, jv + 3);
    }
  }
}

/* the swept box of image n over this step (lo[3], hi[3]) */
void FixRBCBounceBack::swept_box(int n, double dt, double *box) const
{
  double **x = atom->x, **v = atom->v;
  const double vscale = frozen ? 0.0 : 1.0;
  const int *jv = &img[3 * n];
  for (int k = 0; k < 3; k++) {
    double lo = 1e300, hi = -1e300;
    for (int a = 0; a < 3; a++) {
      const double xn = x[jv[a]][k], xo = xn - vscale * dt * v[jv[a]][k];
      lo = std::min(lo, std::min(xn, xo));
      hi = std::max(hi, std::max(xn, xo));
    }
    box[k] = lo;
    box[3 + k] = hi;
  }
}

/* Rebuilt with the neighbour lists (or every step when the neighbour settings do not bound the motion): the
   images, their boxes dilated by `drift` (how far any atom can move from its position now until the next build:
   skin/2 when LAMMPS built its lists this step or at the set-up, else skin), a grid of those boxes, and for every owned
   particle the images whose dilated box its own dilated path box overlaps (a pair list, as LAMMPS's neighbour
   lists). Within that interval no other image can meet the particle's path. */
void FixRBCBounceBack::rebuild(double dt)
{
  double **x = atom->x, **v = atom->v;
  const int nlocal = atom->nlocal, nall = nlocal + atom->nghost;
  build_images();
  const int nimg = (int) img.size() / 3;
  const double drift = reuse ? (update->ntimestep == neighbor->lastcall ? 0.5 : 1.0) * neighbor->skin : 0.0;
  sbox.resize((size_t) 6 * nimg);
  double glo[3] = {1e300, 1e300, 1e300}, ghi[3] = {-1e300, -1e300, -1e300}, edge_sum = 0.0;
  for (int n = 0; n < nimg; n++) {
    double *b = &sbox[(size_t) 6 * n];
    swept_box(n, dt, b);
    double wmax = 0.0;
    for (int k = 0; k < 3; k++) {
      b[k] -= drift;
      b[3 + k] += drift;
      glo[k] = std::min(glo[k], b[k]);
      ghi[k] = std::max(ghi[k], b[3 + k]);
      wmax = std::max(wmax, b[3 + k] - b[k]);
    }
    edge_sum += wmax;
  }
  stamp.assign(nimg, -1);
  stamp_counter = 0;
  img_built = neighbor->lastcall;
  img_nall = nall;
  grid_start.clear();
  pair_start.assign(nlocal + 1, 0);
  pair_img.clear();
  needed.clear();
  if (nimg == 0) return;

  // grid of the dilated boxes, bins about one mean box edge wide (at most MAX_BINS)
  double bw = std::max(GRID_BIN_PER_BOX * edge_sum / nimg, 1e-12);
  for (;;) {
    double total = 1.0;
    for (int k = 0; k < 3; k++) {
      grid_n[k] = std::max(1, (int) ((ghi[k] - glo[k]) / bw));
      total *= grid_n[k];
    }
    if (total <= MAX_BINS) break;
    bw *= 1.5;
  }
  for (int k = 0; k < 3; k++) {
    grid_lo[k] = glo[k];
    grid_inv[k] = grid_n[k] / std::max(ghi[k] - glo[k], 1e-300);
  }
  const int nbins = grid_n[0] * grid_n[1] * grid_n[2];
  grid_start.assign(nbins + 1, 0);
  for (int pass = 0; pass < 2; pass++) {
    if (pass == 1) {
      for (int q = 0; q < nbins; q++) grid_start[q + 1] += grid_start[q];
      grid_item.resize(grid_start[nbins]);
    }
    for (int n = 0; n < nimg; n++) {
      const double *b = &sbox[(size_t) 6 * n];
      int b0[3], b1[3];
      bins_of(b, b + 3, b0, b1);
      for (int bz = b0[2]; bz <= b1[2]; bz++)
        for (int by = b0[1]; by <= b1[1]; by++)
          for (int bx = b0[0]; bx <= b1[0]; bx++) {
            const int q = (bz * grid_n[1] + by) * grid_n[0] + bx;
            if (pass == 0) grid_start[q + 1]++;
            else grid_item[grid_start[q]++] = n;
          }
    }
  }
  // the fill advanced each start to the next bin's: shift back
  for (int q = nbins; q > 0; q--) grid_start[q] = grid_start[q - 1];
  grid_start[0] = 0;

  // pair lists: particle path box (now) + drift against the dilated image boxes
  std::vector<char> used(nimg, 0);
  const int *mask = atom->mask;
  for (int i = 0; i < nlocal; i++) {
    pair_start[i] = (int) pair_img.size();
    if (!(mask[i] & groupbit)) continue;
    double plo[3], phi[3];
    for (int k = 0; k < 3; k++) {
      const double xo = x[i][k] - dt * v[i][k];
      plo[k] = std::min(xo, x[i][k]) - drift;
      phi[k] = std::max(xo, x[i][k]) + drift;
    }
    int b0[3], b1[3];
    bins_of(plo, phi, b0, b1);
    ++stamp_counter;
    for (int bz = b0[2]; bz <= b1[2]; bz++)
      for (int by = b0[1]; by <= b1[1]; by++)
        for (int bx = b0[0]; bx <= b1[0]; bx++) {
          const int q = (bz * grid_n[1] + by) * grid_n[0] + bx;
          for (int it = grid_start[q]; it < grid_start[q + 1]; it++) {
            const int n = grid_item[it];
            if (stamp[n] == stamp_counter) continue;
            stamp[n] = stamp_counter;
            const double *b = &sbox[(size_t) 6 * n];
            if (phi[0] < b[0] || plo[0] > b[3] || phi[1] < b[1] || plo[1] > b[4] || phi[2] < b[2] || plo[2] > b[5])
              continue;
            pair_img.push_back(n);
            used[n] = 1;
          }
        }
  }
  pair_start[nlocal] = (int) pair_img.size();
  for (int n = 0; n < nimg; n++)
    if (used[n]) needed.push_back(n);
  geo.resize((size_t) GEO * nimg);
}

/* bins of the grid that the box [lo, hi] overlaps (clamped to the grid) */
void FixRBCBounceBack::bins_of(const double *lo, const double *hi, int *b0, int *b1) const
{
  for (int k = 0; k < 3; k++) {
    // truncation of a value >= 0 is floor
    b0[k] = std::min(grid_n[k] - 1, (int) std::max(0.0, (lo[k] - grid_lo[k]) * grid_inv[k]));
    b1[k] = std::min(grid_n[k] - 1, (int) std::max(0.0, (hi[k] - grid_lo[k]) * grid_inv[k]));
  }
}

/* every image of some pair list, this step: vertex a at the start and end of the step and the plane normals
   (e1 x e2) at both, so that f(0) and f(1) of the coplanarity cubic cost two dot products per pair */
void FixRBCBounceBack::step_geometry(double dt)
{
  double **x = atom->x, **v = atom->v;
  const double vscale = frozen ? 0.0 : 1.0;
  for (int n : needed) {
    const int *jv = &img[3 * n];
    double *g = &geo[(size_t) GEO * n];
    double xo[3][3], e1[3], e2[3];
    for (int a = 0; a < 3; a++)
      for (int k = 0; k < 3; k++) xo[a][k] = x[jv[a]][k] - vscale * dt * v[jv[a]][k];
    for (int k = 0; k < 3; k++) {
      g[k] = xo[0][k];
      g[3 + k] = x[jv[0]][k];
      e1[k] = xo[1][k] - xo[0][k];
      e2[k] = xo[2][k] - xo[0][k];
    }
    cross3(e1, e2, &g[6]);
    for (int k = 0; k < 3; k++) {
      e1[k] = x[jv[1]][k] - x[jv[0]][k];
      e2[k] = x[jv[2]][k] - x[jv[0]][k];
    }
    cross3(e1, e2, &g[9]);
  }
}

/* a crossing of particle i with image n on the part s > s_lo of its path: keep it if it is the earliest */
void FixRBCBounceBack::try_crossing(int i, int n, double dt)
{
  Crossing cr;
  const int *jv = &img[3 * n];
  crossing_of(atom->x, atom->v, jv, i, dt, frozen ? 0.0 : 1.0, cr);
  const double s0 = s_lo[i];
  const double f0 = cr.f(s0), f1 = cr.f(1.0);
  if (!(f0 * f1 < 0.0)) return;
  double w[3];
  const double s = cr.earliest_inside(s0, w);
  if (s < 0.0 || s >= hit_s[i]) return;
  hit_s[i] = s;
  hit_img[i] = n;
  hit_w[4 * i] = w[0];
  hit_w[4 * i + 1] = w[1];
  hit_w[4 * i + 2] = w[2];
  hit_w[4 * i + 3] = f0 > 0.0 ? 1.0 : -1.0;
  hit_j[3 * i] = jv[0];
  hit_j[3 * i + 1] = jv[1];
  hit_j[3 * i + 2] = jv[2];
}

/* earliest collision (hit_s <= 1, else 2) of each candidate particle with the triangle images, on the part
   s > s_lo of its path x - (1 - s) dt v (for a bounced particle: the reflected path from its collision point).
   First pass: the particle's pair list, each pair first by the sign of the plane distance at both ends of the
   step. Later passes (a reflected path, which may leave the particle's own region): the grid of dilated boxes. */
void FixRBCBounceBack::detect(double dt, bool first)
{
  double **x = atom->x, **v = atom->v;
  for (int i : cand) hit_s[i] = 2.0;
  if (grid_start.empty()) return;
  for (int i : cand) {
    double xo[3];
    for (int k = 0; k < 3; k++) xo[k] = x[i][k] - dt * v[i][k];
    if (first) {
      for (int it = pair_start[i]; it < pair_start[i + 1]; it++) {
        const int n = pair_img[it];
        const double *g = &geo[(size_t) GEO * n];
        const double f0 = (xo[0] - g[0]) * g[6] + (xo[1] - g[1]) * g[7] + (xo[2] - g[2]) * g[8];
        const double f1 = (x[i][0] - g[3]) * g[9] + (x[i][1] - g[4]) * g[10] + (x[i][2] - g[5]) * g[11];
        if ((f0 > 0.0 && f1 > 0.0) || (f0 < 0.0 && f1 < 0.0)) continue;  // same side at both ends
        try_crossing(i, n, dt);
      }
      continue;
    }
    double plo[3], phi[3];
    for (int k = 0; k < 3; k++) {
      plo[k] = std::min(xo[k], x[i][k]);
      phi[k] = std::max(xo[k], x[i][k]);
    }
    int b0[3], b1[3];
    bins_of(plo, phi, b0, b1);
    if (++stamp_counter == 0x7fffffff) {
      stamp_counter = 0;
      std::fill(stamp.begin(), stamp.end(), -1);
    }
    for (int bz = b0[2]; bz <= b1[2]; bz++)
      for (int by = b0[1]; by <= b1[1]; by++)
        for (int bx = b0[0]; bx <= b1[0]; bx++) {
          const int q = (bz * grid_n[1] + by) * grid_n[0] + bx;
          for (int it = grid_start[q]; it < grid_start[q + 1]; it++) {
            const int n = grid_item[it];
            if (stamp[n] == stamp_counter) continue;
            stamp[n] = stamp_counter;
            if (n == last_img[i]) continue;
            const double *b = &sbox[(size_t) 6 * n];
            if (phi[0] < b[0] || plo[0] > b[3] || phi[1] < b[1] || plo[1] > b[4] || phi[2] < b[2] || plo[2] > b[5])
              continue;
            try_crossing(i, n, dt);
          }
        }
  }
}

void FixRBCBounceBack::pre_force(int)
{
  const double dt = update->dt;
  const int nlocal = atom->nlocal, nall = nlocal + atom->nghost;
  double **v = atom->v;
  const int *mask = atom->mask;
  grow_arrays();

  if (!reuse || img_built < 0 || img_built != neighbor->lastcall || img_nall != nall) rebuild(dt);
  step_geometry(dt);

  // pass 1: every owned fluid particle on its whole path; later passes: the particles just bounced, on the rest of
  // their (reflected) path, against the other triangles (a bounce near a fold or between two close membranes can
  // send a particle through a neighbouring triangle)
  cand.clear();
  for (int i = 0; i < nlocal; i++) {
    if (!(mask[i] & groupbit)) continue;
    s_lo[i] = 0.0;
    last_img[i] = -1;
    cand.push_back(i);
  }
  memset(changed, 0, sizeof(int) * nall);
  if (!frozen)
    for (int i = 0; i < nall; i++) dv[i][0] = dv[i][1] = dv[i][2] = 0.0;
  double local_collisions = 0.0;
  const int passes = correct_position ? MAX_PASSES : 1;  // `position no`: one reflection, nothing else
  for (int pass = 0; pass < passes && !cand.empty(); pass++) {
    detect(dt, pass == 0);
    bounced.clear();
    for (int i : cand)
      if (hit_s[i] <= 1.0) bounced.push_back(i);
    const bool last = correct_position && pass == passes - 1;
    if (last) mine_unresolved += (double) bounced.size();
    for (int i : bounced) mine_rescues += bounce(i, dt, last);
    local_collisions += (double) bounced.size();
    cand.swap(bounced);
  }
  mine_step = local_collisions;
  mine_collisions += local_collisions;

  // ghosts: the vertex velocity changes go to their owners, then the changed atoms' ghost copies are refreshed
  // (both communications are sparse: only changed atoms travel)
  if (!frozen) {
    comm->reverse_comm(this);
    for (int i = 0; i < nlocal; i++)
      if (changed[i])
        for (int k = 0; k < 3; k++) v[i][k] += dv[i][k];
  }
  for (int i = nlocal; i < nall; i++) changed[i] = 0;
  comm->forward_comm(this);
}

/* bounce-back of particle i at its collision hit_s[i]; returns 1 if it needed the rescue position (always taken
   with `stop`: the particle ends the step at the triangle's material point, eps on its own side) */
int FixRBCBounceBack::bounce(int i, double dt, bool stop)
{
  double **x = atom->x, **v = atom->v, **vest = atom->vest;
  const double *rmass = atom->rmass, *mass = atom->mass;
  const int *type = atom->type;
  const double vscale = frozen ? 0.0 : 1.0;
  const double s = hit_s[i], *w = &hit_w[4 * i], side0 = hit_w[4 * i + 3];
  const int *j = &hit_j[3 * i];
  double u[3] = {0.0, 0.0, 0.0}, xm[3] = {0.0, 0.0, 0.0};
  for (int a = 0; a < 3; a++)
    for (int k = 0; k < 3; k++) {
      u[k] += w[a] * vscale * v[j[a]][k];
      xm[k] += w[a] * x[j[a]][k];
    }
  double vn[3], xn[3];
  for (int k = 0; k < 3; k++) {
    const double xc = x[i][k] - (1.0 - s) * dt * v[i][k];  // collision point
    vn[k] = 2.0 * u[k] - v[i][k];
    xn[k] = xc + (1.0 - s) * dt * vn[k];
  }
  // end-of-step side: at least eps on the particle's own side of the triangle, else the rescue position
  int rescued = 0;
  double e1[3], e2[3], nrm[3], d[3];
  sub3(x[j[1]], x[j[0]], e1);
  sub3(x[j[2]], x[j[0]], e2);
  cross3(e1, e2, nrm);
  const double nlen = std::sqrt(dot3(nrm, nrm));
  sub3(xn, x[j[0]], d);
  if (nlen > 0.0 && (stop || side0 * dot3(nrm, d) < eps * nlen)) {
    for (int k = 0; k < 3; k++) xn[k] = xm[k] + side0 * eps * nrm[k] / nlen;
    rescued = 1;
  }
  const double mi = rmass ? rmass[i] : mass[type[i]];
  double dp[3];
  for (int k = 0; k < 3; k++) {
    dp[k] = mi * (vn[k] - v[i][k]);
    if (vest) vest[i][k] += vn[k] - v[i][k];
    v[i][k] = vn[k];
    if (correct_position) x[i][k] = xn[k];
    mine_impulse[k] -= dp[k];
  }
  changed[i] = 1;
  if (!frozen)
    for (int a = 0; a < 3; a++) {
      const double mj = rmass ? rmass[j[a]] : mass[type[j[a]]];
      for (int k = 0; k < 3; k++) dv[j[a]][k] -= w[a] * dp[k] / mj;
      changed[j[a]] = 1;
    }
  // the rest of the path starts at the collision; with the position correction off it restarts at 0
  s_lo[i] = correct_position ? s : 0.0;
  last_img[i] = hit_img[i];
  return rescued;
}

/* sparse reverse communication of the vertex velocity changes: a count, then (offset, dv) per changed ghost */
int FixRBCBounceBack::pack_reverse_comm(int n, int first, double *buf)
{
  if (n == 0) return 0;
  int m = 1, count = 0;
  for (int i = first; i < first + n; i++) {
    if (!changed[i]) continue;
    buf[m++] = (double) (i - first);
    buf[m++] = dv[i][0];
    buf[m++] = dv[i][1];
    buf[m++] = dv[i][2];
    count++;
  }
  buf[0] = (double) count;
  return m;
}

void FixRBCBounceBack::unpack_reverse_comm(int n, int *list, double *buf)
{
  if (n == 0) return;
  const int count = (int) buf[0];
  int m = 1;
  for (int c = 0; c < count; c++) {
    const int j = list[(int) buf[m++]];
    dv[j][0] += buf[m++];
    dv[j][1] += buf[m++];
    dv[j][2] += buf[m++];
    changed[j] = 1;  // an owner (or a ghost that passes it on in a later swap)
  }
}

/* sparse forward communication of the atoms the fix changed: a count, then (offset, x, v, vest) per atom */
int FixRBCBounceBack::pack_forward_comm(int n, int *list, double *buf, int pbc_flag, int *pbc)
{
  if (n == 0) return 0;
  double **x = atom->x, **v = atom->v, **vest = atom->vest;
  double dx = 0.0, dy = 0.0, dz = 0.0;
  if (pbc_flag) {
    if (domain->triclinic) {
      dx = pbc[0] * domain->xprd + pbc[5] * domain->xy + pbc[4] * domain->xz;
      dy = pbc[1] * domain->yprd + pbc[3] * domain->yz;
    } else {
      dx = pbc[0] * domain->xprd;
      dy = pbc[1] * domain->yprd;
    }
    dz = pbc[2] * domain->zprd;
  }
  int m = 1, count = 0;
  for (int c = 0; c < n; c++) {
    const int j = list[c];
    if (!changed[j]) continue;
    buf[m++] = (double) c;
    buf[m++] = x[j][0] + dx;
    buf[m++] = x[j][1] + dy;
    buf[m++] = x[j][2] + dz;
    buf[m++] = v[j][0];
    buf[m++] = v[j][1];
    buf[m++] = v[j][2];
    for (int k = 0; k < 3; k++) buf[m++] = vest ? vest[j][k] : 0.0;
    count++;
  }
  buf[0] = (double) count;
  return m;
}

void FixRBCBounceBack::unpack_forward_comm(int n, int first, double *buf)
{
  if (n == 0) return;
  double **x = atom->x, **v = atom->v, **vest = atom->vest;
  const int count = (int) buf[0];
  int m = 1;
  for (int c = 0; c < count; c++) {
    const int j = first + (int) buf[m++];
    for (int k = 0; k < 3; k++) x[j][k] = buf[m++];
    for (int k = 0; k < 3; k++) v[j][k] = buf[m++];
    for (int k = 0; k < 3; k++) {
      if (vest) vest[j][k] = buf[m];
      m++;
    }
    changed[j] = 1;  // a ghost that a later swap may pass on
  }
}

/* the tallies of all ranks (once per step, when first asked) */
void FixRBCBounceBack::reduce_tallies()
{
  if (reduced_step == update->ntimestep) return;
  double mine[8] = {mine_step, mine_collisions, mine_rescues, mine_unresolved, mine_impulse[0], mine_impulse[1],
                    mine_impulse[2], 0.0},
         all[8];
  MPI_Allreduce(mine, all, 8, MPI_DOUBLE, MPI_SUM, world);
  step_collisions = all[0];
  total_collisions = all[1];
  total_rescues = all[2];
  total_unresolved = all[3];
  for (int k = 0; k < 3; k++) impulse_total[k] = all[4 + k];
  reduced_step = update->ntimestep;
}

double FixRBCBounceBack::compute_vector(int n)
{
  reduce_tallies();
  if (n == 0) return step_collisions;
  if (n == 1) return total_collisions;
  if (n == 2) return total_rescues;
  if (n == 6) return total_unresolved;
  return impulse_total[n - 3];
}

double FixRBCBounceBack::memory_usage()
{
  return (double) nmax_dv * (3 * sizeof(double) + sizeof(int)) +
      (double) nmax_hit * (6 * sizeof(double) + 6 * sizeof(int)) +
      (double) tri_tags.size() * sizeof(tagint) + (double) tri_first.size() * sizeof(int) +
      (double) img.size() * sizeof(int) + (double) geo.size() * sizeof(double) +
      (double) (stamp.size() + grid_start.size() + grid_item.size()) * sizeof(int);
}
