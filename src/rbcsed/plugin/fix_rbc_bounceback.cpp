/* fix rbc/bounceback: see fix_rbc_bounceback.h for the method, its sources and the parallel scheme. */
#include "fix_rbc_bounceback.h"

#include "atom.h"
#include "comm.h"
#include "domain.h"
#include "error.h"
#include "force.h"
#include "memory.h"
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

}    // namespace

FixRBCBounceBack::FixRBCBounceBack(LAMMPS *_lmp, int narg, char **arg) :
    Fix(_lmp, narg, arg), angletype(0), frozen(0), correct_position(1), eps(1e-5), ntri_global(0), nmax_dv(0),
    nmax_hit(0), dv(nullptr), hit_s(nullptr), hit_w(nullptr), hit_j(nullptr), step_collisions(0.0),
    total_collisions(0.0), total_rescues(0.0), s_lo(nullptr), last_img(nullptr), hit_img(nullptr), extent(0.0),
    total_unresolved(0.0)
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
  for (int k = 0; k < 3; k++) impulse_mine[k] = impulse_total[k] = 0.0;
  vector_flag = 1;
  size_vector = 7;
  global_freq = 1;
  extvector = 0;
  comm_reverse = 3;
}

FixRBCBounceBack::~FixRBCBounceBack()
{
  memory->destroy(dv);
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
}

void FixRBCBounceBack::setup(int) { gather_triangles(); }

/* every rank gets the vertex tags of all triangles (each angle is stored once, by the owner of its atom 2) */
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
  tri_tags.assign(total, 0);
  MPI_Allgatherv(mine.data(), nmine, MPI_LMP_TAGINT, tri_tags.data(), counts.data(), displs.data(),
                 MPI_LMP_TAGINT, world);
  ntri_global = total / 3;
  if (ntri_global == 0) error->all(FLERR, "fix rbc/bounceback: no triangle (angle) found");
}

void FixRBCBounceBack::grow_arrays()
{
  const int nall = atom->nlocal + atom->nghost;
  if (nall > nmax_dv) {
    nmax_dv = atom->nmax > nall ? atom->nmax : nall;
    memory->destroy(dv);
    memory->create(dv, nmax_dv, 3, "rbc/bounceback:dv");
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

void FixRBCBounceBack::pre_force(int)
{
  const double dt = update->dt;
  const int nlocal = atom->nlocal, nall = nlocal + atom->nghost;
  double **x = atom->x, **v = atom->v;
  const int *mask = atom->mask;
  grow_arrays();
  const double vscale = frozen ? 0.0 : 1.0;  // frozen vertices: not integrated, v = 0, x(t) = x(t + dt)

  // triangle images on this rank: vertex triples (local/ghost indices) and swept boxes
  img.clear();
  box.clear();
  extent = 0.0;
  const double *half = domain->prd_half;
  const int *periodic = domain->periodicity;
  for (int t = 0; t < ntri_global; t++) {
    const int m1 = atom->map(tri_tags[3 * t]), m2 = atom->map(tri_tags[3 * t + 1]),
              m3 = atom->map(tri_tags[3 * t + 2]);
    if (m1 < 0 || m2 < 0 || m3 < 0) continue;
    for (int j1 = m1; j1 >= 0; j1 = atom->sametag[j1]) {
      const int jv[3] = {j1, domain->closest_image(j1, m2), domain->closest_image(j1, m3)};
      bool whole = true;
      double lo[3], hi[3];
      for (int k = 0; k < 3 && whole; k++) {
        lo[k] = 1e300;
        hi[k] = -1e300;
        for (int a = 0; a < 3; a++) {
          const double xn = x[jv[a]][k], xo = xn - vscale * dt * v[jv[a]][k];
          lo[k] = std::min(lo[k], std::min(xn, xo));
          hi[k] = std::max(hi[k], std::max(xn, xo));
        }
        // a missing image shows as an "edge" longer than half the box: the triangle is not whole here
        if (periodic[k] && hi[k] - lo[k] > half[k]) whole = false;
      }
      if (!whole) continue;
      img.insert(img.end(), jv, jv + 3);
      box.insert(box.end(), lo, lo + 3);
      box.insert(box.end(), hi, hi + 3);
      for (int k = 0; k < 3; k++) extent = std::max(extent, hi[k] - lo[k]);
    }
  }

  // pass 1: every owned fluid particle on its whole path; later passes: the particles just bounced, on the rest of
  // their (reflected) path, against the other triangles (a bounce near a fold or between two close membranes can
  // send a particle through a neighbouring triangle)
  for (int i = 0; i < nall; i++) dv[i][0] = dv[i][1] = dv[i][2] = 0.0;
  std::vector<int> cand;
  for (int i = 0; i < nlocal; i++) {
    s_lo[i] = 0.0;
    last_img[i] = -1;
    if (mask[i] & groupbit) cand.push_back(i);
  }
  double local_collisions = 0.0, local_rescues = 0.0, local_unresolved = 0.0;
  for (int k = 0; k < 3; k++) impulse_mine[k] = 0.0;
  const int passes = correct_position ? MAX_PASSES : 1;  // `position no`: one reflection, nothing else
  for (int pass = 0; pass < passes && !cand.empty(); pass++) {
    detect(cand, dt);
    std::vector<int> bounced;
    for (int i : cand)
      if (hit_s[i] <= 1.0) bounced.push_back(i);
    const bool last = correct_position && pass == passes - 1;
    if (last) local_unresolved += (double) bounced.size();
    for (int i : bounced) local_rescues += bounce(i, dt, last);
    local_collisions += (double) bounced.size();
    cand.swap(bounced);
  }

  double mine[6] = {local_collisions, local_rescues, impulse_mine[0], impulse_mine[1], impulse_mine[2],
                    local_unresolved},
         all[6];
  MPI_Allreduce(mine, all, 6, MPI_DOUBLE, MPI_SUM, world);
  step_collisions = all[0];
  total_collisions += all[0];
  total_rescues += all[1];
  for (int k = 0; k < 3; k++) impulse_total[k] += all[2 + k];
  total_unresolved += all[5];
  if (step_collisions > 0.0) {
    if (!frozen) {
      comm->reverse_comm(this);
      for (int i = 0; i < nlocal; i++)
        for (int k = 0; k < 3; k++) v[i][k] += dv[i][k];
    }
    comm->forward_comm();  // ghosts: the corrected particle positions and velocities, the new vertex velocities
  }
}

/* earliest collision (hit_s <= 1, else 2) of each candidate particle with the triangle images, on the part
   s > s_lo of its path x - (1 - s) dt v (for a bounced particle: the reflected path from its collision point) */
void FixRBCBounceBack::detect(const std::vector<int> &cand, double dt)
{
  double **x = atom->x, **v = atom->v;
  double plo[3] = {1e300, 1e300, 1e300}, phi[3] = {-1e300, -1e300, -1e300}, maxdisp = 0.0;
  for (int i : cand) {
    hit_s[i] = 2.0;
    for (int k = 0; k < 3; k++) {
      plo[k] = std::min(plo[k], x[i][k]);
      phi[k] = std::max(phi[k], x[i][k]);
    }
    maxdisp = std::max(maxdisp, dt * std::sqrt(dot3(v[i], v[i])));
  }
  const int nimg = (int) img.size() / 3;
  if (nimg == 0) return;
  double binsize = extent + 2.0 * maxdisp + 1e-12;
  for (;;) {
    double total = 1.0;
    for (int k = 0; k < 3; k++) {
      bin_n[k] = std::max(1, (int) std::floor((phi[k] - plo[k]) / binsize));
      total *= bin_n[k];
    }
    if (total <= MAX_BINS) break;
    binsize *= 1.5;
  }
  for (int k = 0; k < 3; k++) {
    bin_lo[k] = plo[k];
    bin_w[k] = std::max((phi[k] - plo[k]) / bin_n[k], binsize);
  }
  bin_pad = maxdisp;
  bin_head.assign(bin_n[0] * bin_n[1] * bin_n[2], -1);
  bin_next.resize(atom->nlocal);
  for (int i : cand) {
    int b[3];
    for (int k = 0; k < 3; k++)
      b[k] = std::min(bin_n[k] - 1, std::max(0, (int) ((x[i][k] - bin_lo[k]) / bin_w[k])));
    const int id = (b[2] * bin_n[1] + b[1]) * bin_n[0] + b[0];
    bin_next[i] = bin_head[id];
    bin_head[id] = i;
  }
  for (int n = 0; n < nimg; n++) {
    const double *lo = &box[6 * n], *hi = &box[6 * n + 3];
    bool away = false;
    for (int k = 0; k < 3; k++)
      if (lo[k] > phi[k] + maxdisp || hi[k] < plo[k] - maxdisp) away = true;
    if (!away) test_triangle(n, dt);
  }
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
    impulse_mine[k] -= dp[k];
  }
  if (!frozen)
    for (int a = 0; a < 3; a++) {
      const double mj = rmass ? rmass[j[a]] : mass[type[j[a]]];
      for (int k = 0; k < 3; k++) dv[j[a]][k] -= w[a] * dp[k] / mj;
    }
  // the rest of the path starts at the collision; with the position correction off it restarts at 0
  s_lo[i] = correct_position ? s : 0.0;
  last_img[i] = hit_img[i];
  return rescued;
}

/* the binned candidates near triangle image n */
void FixRBCBounceBack::test_triangle(int n, double dt)
{
  double **x = atom->x, **v = atom->v;
  const double vscale = frozen ? 0.0 : 1.0;
  const int *jv = &img[3 * n];
  const double *lo = &box[6 * n], *hi = &box[6 * n + 3];
  const int *nbin = bin_n;
  int b0[3], b1[3];
  for (int k = 0; k < 3; k++) {
    b0[k] = std::min(nbin[k] - 1, std::max(0, (int) std::floor((lo[k] - bin_pad - bin_lo[k]) / bin_w[k])));
    b1[k] = std::min(nbin[k] - 1, std::max(0, (int) std::floor((hi[k] + bin_pad - bin_lo[k]) / bin_w[k])));
  }
  const double *xa = x[jv[0]], *xb = x[jv[1]], *xc = x[jv[2]];
  double da[3], db[3], dc[3];
  for (int k = 0; k < 3; k++) {
    da[k] = vscale * dt * v[jv[0]][k];
    db[k] = vscale * dt * v[jv[1]][k];
    dc[k] = vscale * dt * v[jv[2]][k];
  }
  Crossing cr;
  for (int k = 0; k < 3; k++) {
    cr.de1[k] = db[k] - da[k];
    cr.de2[k] = dc[k] - da[k];
    cr.e1o[k] = (xb[k] - xa[k]) - cr.de1[k];
    cr.e2o[k] = (xc[k] - xa[k]) - cr.de2[k];
  }
  for (int bz = b0[2]; bz <= b1[2]; bz++)
    for (int by = b0[1]; by <= b1[1]; by++)
      for (int bx = b0[0]; bx <= b1[0]; bx++)
        for (int i = bin_head[(bz * nbin[1] + by) * nbin[0] + bx]; i >= 0; i = bin_next[i]) {
          if (n == last_img[i]) continue;
          double dp[3], xo[3];
          bool apart = false;
          for (int k = 0; k < 3 && !apart; k++) {
            dp[k] = dt * v[i][k];
            xo[k] = x[i][k] - dp[k];
            if (std::max(xo[k], x[i][k]) < lo[k] || std::min(xo[k], x[i][k]) > hi[k]) apart = true;
          }
          if (apart) continue;
          for (int k = 0; k < 3; k++) {
            cr.dq[k] = dp[k] - da[k];
            cr.qo[k] = (xo[k] - xa[k]) + da[k];  // p0 - a0 = (x_p - dp) - (x_a - da)
          }
          cr.coefficients();
          const double s0 = s_lo[i];
          const double f0 = cr.f(s0), f1 = cr.f(1.0);
          if (!(f0 * f1 < 0.0)) continue;
          double w[3];
          const double s = cr.earliest_inside(s0, w);
          if (s < 0.0 || s >= hit_s[i]) continue;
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
}

int FixRBCBounceBack::pack_reverse_comm(int n, int first, double *buf)
{
  int m = 0;
  for (int i = first; i < first + n; i++) {
    buf[m++] = dv[i][0];
    buf[m++] = dv[i][1];
    buf[m++] = dv[i][2];
  }
  return m;
}

void FixRBCBounceBack::unpack_reverse_comm(int n, int *list, double *buf)
{
  int m = 0;
  for (int i = 0; i < n; i++) {
    const int j = list[i];
    dv[j][0] += buf[m++];
    dv[j][1] += buf[m++];
    dv[j][2] += buf[m++];
  }
}

double FixRBCBounceBack::compute_vector(int n)
{
  if (n == 0) return step_collisions;
  if (n == 1) return total_collisions;
  if (n == 2) return total_rescues;
  if (n == 6) return total_unresolved;
  return impulse_total[n - 3];
}

double FixRBCBounceBack::memory_usage()
{
  return (double) nmax_dv * 3 * sizeof(double) + (double) nmax_hit * (5 * sizeof(double) + 3 * sizeof(int)) +
      (double) tri_tags.size() * sizeof(tagint);
}
