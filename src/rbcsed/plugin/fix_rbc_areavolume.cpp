/* fix rbc/areavolume: see fix_rbc_areavolume.h for the energy, its source and the parallel scheme. */
#include "fix_rbc_areavolume.h"

#include "atom.h"
#include "comm.h"
#include "domain.h"
#include "error.h"
#include "force.h"
#include "memory.h"
#include "neighbor.h"
#include "update.h"
#include "utils.h"

#include "rbcsed_timers.h"

#include <cmath>
#include <cstring>
#include <mpi.h>

using namespace LAMMPS_NS;
using namespace FixConst;

static inline void cross(const double *a, const double *b, double *c)
{
  c[0] = a[1] * b[2] - a[2] * b[1];
  c[1] = a[2] * b[0] - a[0] * b[2];
  c[2] = a[0] * b[1] - a[1] * b[0];
}

/* doubles kept per owned triangle between the two passes of evaluate() */
static constexpr int TRIGEOM = 10;

/* minimum-image convention for an orthogonal box (same rule as Domain::minimum_image, without its
   per-call std::string argument, which dominated the cost of this fix) */
static inline void min_image(const Domain *domain, double *d)
{
  if (domain->triclinic) {
    domain->minimum_image(FLERR, d);
    return;
  }
  for (int k = 0; k < 3; k++) {
    if (!domain->periodicity[k]) continue;
    const double prd = domain->prd[k], half = domain->prd_half[k];
    while (d[k] > half) d[k] -= prd;
    while (d[k] < -half) d[k] += prd;
  }
}

FixRBCAreaVolume::FixRBCAreaVolume(LAMMPS *_lmp, int narg, char **arg) :
    Fix(_lmp, narg, arg), A0(-1.0), V0(-1.0), ka(0.0), kd(0.0), kv(0.0), local_area(-1.0), maxdrift(-1.0),
    angletype(0), ncell(0), cellbuf(nullptr), cellbuf_mine(nullptr), center(nullptr), ntri(nullptr),
    e_area_global(0.0), e_area_local_mine(0.0), e_volume(0.0), area_total(0.0), volume_total(0.0),
    dev_area(0.0), dev_volume(0.0), have_center(0), maxtri(0), ntri_mine(0), trigeom(nullptr),
    triinfo(nullptr), cellcoef(nullptr), type_area(nullptr)
{
  int iarg = 3;
  while (iarg < narg) {
    if (iarg + 1 >= narg) error->all(FLERR, "fix rbc/areavolume: keyword {} needs a value", arg[iarg]);
    const char *key = arg[iarg];
    if (strcmp(key, "angletype") == 0)
      angletype = utils::inumeric(FLERR, arg[iarg + 1], false, lmp);
    else if (strcmp(key, "local_area_file") == 0)
      area_file = arg[iarg + 1];
    else {
      const double val = utils::numeric(FLERR, arg[iarg + 1], false, lmp);
      if (strcmp(key, "A0") == 0) A0 = val;
      else if (strcmp(key, "V0") == 0) V0 = val;
      else if (strcmp(key, "ka") == 0) ka = val;
      else if (strcmp(key, "kd") == 0) kd = val;
      else if (strcmp(key, "kv") == 0) kv = val;
      else if (strcmp(key, "local_area") == 0) local_area = val;
      else if (strcmp(key, "maxdrift") == 0) maxdrift = val;
      else error->all(FLERR, "fix rbc/areavolume: unknown keyword {}", key);
    }
    iarg += 2;
  }
  if (!area_file.empty()) read_type_areas(area_file.c_str());
  if (A0 <= 0.0 || V0 <= 0.0) error->all(FLERR, "fix rbc/areavolume needs A0 > 0 and V0 > 0");
  if (ka < 0.0 || kd < 0.0 || kv < 0.0) error->all(FLERR, "fix rbc/areavolume needs ka, kd, kv >= 0");
  if (local_area == 0.0 || (local_area < 0.0 && local_area != -1.0))
    error->all(FLERR, "fix rbc/areavolume: local_area must be > 0");

  scalar_flag = 1;
  vector_flag = 1;
  size_vector = 9;
  global_freq = 1;
  extscalar = 1;
  extvector = 1;
  energy_global_flag = 1;
  virial_global_flag = 1;
  thermo_virial = 1;
}

FixRBCAreaVolume::~FixRBCAreaVolume()
{
  memory->destroy(cellbuf);
  memory->destroy(cellbuf_mine);
  memory->destroy(center);
  memory->destroy(ntri);
  memory->destroy(trigeom);
  memory->destroy(triinfo);
  memory->destroy(cellcoef);
  memory->destroy(type_area);
}

/* per-angle-type rest areas Aj0 ("type area" per line, # comments) for the stress-free local-area term */
void FixRBCAreaVolume::read_type_areas(const char *file)
{
  const int n = atom->nangletypes;
  if (n <= 0) error->all(FLERR, "fix rbc/areavolume local_area_file: no angle types defined (read_data first)");
  memory->destroy(type_area);
  memory->create(type_area, n + 1, "rbc/areavolume:type_area");
  for (int t = 0; t <= n; t++) type_area[t] = -1.0;
  if (comm->me == 0) {
    FILE *fp = fopen(file, "r");
    if (!fp) error->one(FLERR, "fix rbc/areavolume: cannot open local_area_file {}", file);
    char line[256];
    while (fgets(line, sizeof(line), fp)) {
      if (line[0] == '#' || line[0] == '\n') continue;
      int t;
      double a;
      if (sscanf(line, "%d %lg", &t, &a) != 2 || t < 1 || t > n || !(a > 0.0)) {
        fclose(fp);
        error->one(FLERR, "fix rbc/areavolume: bad line in {}: {}", file, line);
      }
      type_area[t] = a;
    }
    fclose(fp);
  }
  MPI_Bcast(type_area, n + 1, MPI_DOUBLE, 0, world);
  for (int t = 1; t <= n; t++)
    if ((angletype == 0 || t == angletype) && type_area[t] <= 0.0)
      error->all(FLERR, "fix rbc/areavolume: local_area_file {} gives no area for angle type {}", file, t);
}

int FixRBCAreaVolume::setmask()
{
  return PRE_REVERSE | MIN_PRE_REVERSE;
}

void FixRBCAreaVolume::init()
{
  if (!atom->molecule_flag) error->all(FLERR, "fix rbc/areavolume needs molecule IDs (atom_style molecular)");
  if (force->angle == nullptr)
    error->all(FLERR, "fix rbc/areavolume needs the triangles as angles: define angle_style zero");
  if (!force->newton_bond) error->all(FLERR, "fix rbc/areavolume needs newton_bond on (`newton on`)");
  allocate_cells();
}

void FixRBCAreaVolume::allocate_cells()
{
  tagint maxmol_mine = 0, maxmol = 0;
  for (int i = 0; i < atom->nlocal; i++) maxmol_mine = MAX(maxmol_mine, atom->molecule[i]);
  MPI_Allreduce(&maxmol_mine, &maxmol, 1, MPI_LMP_TAGINT, MPI_MAX, world);
  if (maxmol <= 0) error->all(FLERR, "fix rbc/areavolume: no atom has a molecule ID > 0 (no cell)");
  if (maxmol != ncell) {
    ncell = (int) maxmol;
    memory->destroy(cellbuf);
    memory->destroy(cellbuf_mine);
    memory->destroy(center);
    memory->destroy(ntri);
    memory->create(cellbuf, 6 * (ncell + 1), "rbc/areavolume:cellbuf");
    memory->create(cellbuf_mine, 6 * (ncell + 1), "rbc/areavolume:cellbuf_mine");
    memory->create(center, 3 * (ncell + 1), "rbc/areavolume:center");
    memory->create(ntri, ncell + 1, "rbc/areavolume:ntri");
    memory->destroy(cellcoef);
    memory->create(cellcoef, 4 * (ncell + 1), "rbc/areavolume:cellcoef");
    have_center = 0;
  }
}

/* 1 and the cell of angle n of the anglelist if it is a membrane triangle, else 0. The cell is the molecule
   of the angle's middle atom (the owned one with newton_bond); count_triangles() checks once at setup that all
   three atoms of every triangle belong to the same molecule. */
int FixRBCAreaVolume::triangle(int n, int &cell) const
{
  int **al = neighbor->anglelist;
  if (angletype > 0 && al[n][3] != angletype) return 0;
  const tagint m = atom->molecule[al[n][1]];
  if (m <= 0 || m > ncell) return 0;
  cell = (int) m;
  return 1;
}

void FixRBCAreaVolume::count_triangles()
{
  double *mine = cellbuf_mine;
  for (int c = 0; c <= ncell; c++) mine[c] = 0.0;
  for (int n = 0; n < neighbor->nanglelist; n++) {
    int c;
    if (!triangle(n, c)) continue;
    int **al = neighbor->anglelist;
    if (atom->molecule[al[n][0]] != c || atom->molecule[al[n][2]] != c)
      error->one(FLERR, "fix rbc/areavolume: triangle (angle) {}-{}-{} spans two molecules", atom->tag[al[n][0]],
                 atom->tag[al[n][1]], atom->tag[al[n][2]]);
    mine[c] += 1.0;
  }
  MPI_Allreduce(mine, ntri, ncell + 1, MPI_DOUBLE, MPI_SUM, world);
}

/* centre of each cell from the unwrapped positions of the atoms this rank owns */
void FixRBCAreaVolume::reduce_centers()
{
  double unwrap[3];
  for (int k = 0; k < 6 * (ncell + 1); k++) cellbuf_mine[k] = 0.0;
  for (int i = 0; i < atom->nlocal; i++) {
    const tagint m = atom->molecule[i];
    if (m <= 0 || m > ncell) continue;
    domain->unmap(atom->x[i], atom->image[i], unwrap);
    double *b = cellbuf_mine + 6 * m;
    b[2] += unwrap[0];
    b[3] += unwrap[1];
    b[4] += unwrap[2];
    b[5] += 1.0;
  }
  MPI_Allreduce(cellbuf_mine, cellbuf, 6 * (ncell + 1), MPI_DOUBLE, MPI_SUM, world);
  for (int c = 1; c <= ncell; c++) {
    const double cnt = cellbuf[6 * c + 5];
    for (int d = 0; d < 3; d++) center[3 * c + d] = cnt > 0 ? cellbuf[6 * c + 2 + d] / cnt : 0.0;
  }
  have_center = 1;
}

void FixRBCAreaVolume::setup(int) {}
void FixRBCAreaVolume::min_setup(int) {}

void FixRBCAreaVolume::setup_pre_reverse(int eflag, int vflag)
{
  allocate_cells();
  count_triangles();
  reduce_centers();
  pre_reverse(eflag, vflag);
}

void FixRBCAreaVolume::min_pre_reverse(int eflag, int vflag)
{
  pre_reverse(eflag, vflag);
}

void FixRBCAreaVolume::pre_reverse(int /*eflag*/, int vflag)
{
  const double t0 = MPI_Wtime();
  if (!have_center) {
    count_triangles();
    reduce_centers();
  }
  evaluate(vflag);
  RbcsedTimers::areavolume_seconds += MPI_Wtime() - t0;
}

void FixRBCAreaVolume::evaluate(int vflag)
{
  double **x = atom->x;
  double **f = atom->f;
  int **al = neighbor->anglelist;
  const int nanglelist = neighbor->nanglelist;
  v_init(vflag);

  // pass 1: geometry of the triangles this rank owns (kept for pass 2), per-cell area and volume sums,
  // and the centres for the next step
  if (nanglelist > maxtri) {
    maxtri = nanglelist;
    memory->destroy(trigeom);
    memory->destroy(triinfo);
    memory->create(trigeom, TRIGEOM * maxtri, "rbc/areavolume:trigeom");
    memory->create(triinfo, 5 * maxtri, "rbc/areavolume:triinfo");
  }
  ntri_mine = 0;
  for (int k = 0; k < 6 * (ncell + 1); k++) cellbuf_mine[k] = 0.0;
  for (int n = 0; n < nanglelist; n++) {
    int c;
    if (!triangle(n, c)) continue;
    const int i1 = al[n][0], i2 = al[n][1], i3 = al[n][2];
    double *g = trigeom + TRIGEOM * ntri_mine;    // d1 (3), e2 = x2 - x1 (3), e3 = x3 - x1 (3), |e2 x e3|
    int *info = triinfo + 5 * ntri_mine;
    info[0] = i1;
    info[1] = i2;
    info[2] = i3;
    info[3] = c;
    info[4] = al[n][3];
    ntri_mine++;
    for (int d = 0; d < 3; d++) {
      g[d] = x[i1][d] - center[3 * c + d];
      g[3 + d] = x[i2][d] - x[i1][d];
      g[6 + d] = x[i3][d] - x[i1][d];
    }
    min_image(domain, g);
    min_image(domain, g + 3);
    min_image(domain, g + 6);
    const double d2[3] = {g[0] + g[3], g[1] + g[4], g[2] + g[5]};
    const double d3[3] = {g[0] + g[6], g[1] + g[7], g[2] + g[8]};
    double nrm[3], t[3];
    cross(g + 3, g + 6, nrm);
    cross(d2, d3, t);
    g[9] = std::sqrt(nrm[0] * nrm[0] + nrm[1] * nrm[1] + nrm[2] * nrm[2]);    // kept: pass 2 needs it too
    cellbuf_mine[6 * c + 0] += 0.5 * g[9];
    cellbuf_mine[6 * c + 1] += (g[0] * t[0] + g[1] * t[1] + g[2] * t[2]) / 6.0;
    cellbuf_mine[6 * c + 2] += g[0];    // offsets of the triangles' first vertices from the centre
    cellbuf_mine[6 * c + 3] += g[1];
    cellbuf_mine[6 * c + 4] += g[2];
    cellbuf_mine[6 * c + 5] += 1.0;
  }
  MPI_Allreduce(cellbuf_mine, cellbuf, 6 * (ncell + 1), MPI_DOUBLE, MPI_SUM, world);

  // per-cell energies and the derivatives dU/dA, dU/dV (identical on every rank)
  e_area_global = e_volume = area_total = volume_total = dev_area = dev_volume = 0.0;
  for (int c = 1; c <= ncell; c++) {
    if (ntri[c] <= 0.0) continue;
    const double A = cellbuf[6 * c + 0], V = cellbuf[6 * c + 1];
    if (!std::isfinite(A) || !std::isfinite(V))
      error->all(FLERR, "rbc/areavolume: non-finite area or volume (NaN) in cell {}: the membrane blew up", c);
    const double da = A / A0 - 1.0, dv = V / V0 - 1.0;
    if (maxdrift > 0.0 && (std::fabs(da) > maxdrift || std::fabs(dv) > maxdrift))
      error->all(FLERR,
                 "rbc/areavolume: area/volume drift in cell {} at step {}: A/A0 = {:.6g}, V/V0 = {:.6g} "
                 "(allowed maxdrift {:.3g}): the membrane blew up or the timestep is too large",
                 c, update->ntimestep, A / A0, V / V0, maxdrift);
    double *cc = cellcoef + 4 * c;
    cc[0] = ka * da;                                           // dU/dA of the global term
    cc[1] = kv * dv;                                           // dU/dV
    cc[2] = local_area > 0.0 ? local_area : A0 / ntri[c];      // Aj0
    cc[3] = 1.0 / cc[2];
    e_area_global += 0.5 * ka * (A - A0) * (A - A0) / A0;
    e_volume += 0.5 * kv * (V - V0) * (V - V0) / V0;
    area_total += A;
    volume_total += V;
    dev_area = MAX(dev_area, std::fabs(da));
    dev_volume = MAX(dev_volume, std::fabs(dv));
  }

  // pass 2: forces of the owned triangles on their (local or ghost) atoms
  e_area_local_mine = 0.0;
  for (int k = 0; k < ntri_mine; k++) {
    const double *g = trigeom + TRIGEOM * k;
    const int *info = triinfo + 5 * k;
    const int c = info[3];
    double d[3][3];
    for (int a = 0; a < 3; a++) {
      d[0][a] = g[a];
      d[1][a] = g[a] + g[3 + a];
      d[2][a] = g[a] + g[6 + a];
    }
    double nrm[3];
    cross(g + 3, g + 6, nrm);
    const double nlen = g[9];
    const double At = 0.5 * nlen;
    const double *cc = cellcoef + 4 * c;
    const double At0 = type_area ? type_area[info[4]] : cc[2];
    const double strain = type_area ? (At - At0) / At0 : (At - At0) * cc[3];
    e_area_local_mine += 0.5 * kd * strain * (At - At0);

    const double dUdA = cc[0] + kd * strain;    // global + local area
    const double dUdV = cc[1];
    const double inv_n = 1.0 / nlen;
    const double nhat[3] = {nrm[0] * inv_n, nrm[1] * inv_n, nrm[2] * inv_n};
    const double hA = 0.5 * dUdA, hV = dUdV / 6.0;
    // dA/dx_k = 1/2 nhat x (x_{k+2} - x_{k+1});  dV/dx_k = 1/6 d_{k+1} x d_{k+2}
    double fk[3][3];
    for (int kk = 0; kk < 3; kk++) {
      const int k1 = (kk + 1) % 3, k2 = (kk + 2) % 3;
      const double edge[3] = {d[k2][0] - d[k1][0], d[k2][1] - d[k1][1], d[k2][2] - d[k1][2]};
      double gA[3], gV[3];
      cross(nhat, edge, gA);
      cross(d[k1], d[k2], gV);
      for (int a = 0; a < 3; a++) fk[kk][a] = -(hA * gA[a] + hV * gV[a]);
    }
    for (int kk = 0; kk < 3; kk++) {
      double *fi = f[info[kk]];
      fi[0] += fk[kk][0];
      fi[1] += fk[kk][1];
      fi[2] += fk[kk][2];
    }

    if (vflag_global) {
      // W = sum_k d_k (x) f_k: the forces of a cell sum to zero, so the reference point drops out
      for (int kk = 0; kk < 3; kk++) {
        virial[0] += d[kk][0] * fk[kk][0];
        virial[1] += d[kk][1] * fk[kk][1];
        virial[2] += d[kk][2] * fk[kk][2];
        virial[3] += d[kk][0] * fk[kk][1];
        virial[4] += d[kk][0] * fk[kk][2];
        virial[5] += d[kk][1] * fk[kk][2];
      }
    }
  }

  // the next evaluation uses as reference point the centre shifted by the mean offset of the first vertices
  // (a point inside the cell that follows it; V does not depend on it, so no loop over atoms is needed)
  for (int c = 1; c <= ncell; c++) {
    const double cnt = cellbuf[6 * c + 5];
    if (cnt > 0)
      for (int k = 0; k < 3; k++) center[3 * c + k] += cellbuf[6 * c + 2 + k] / cnt;
  }
}

double FixRBCAreaVolume::compute_scalar()
{
  double e_local = 0.0;
  MPI_Allreduce(&e_area_local_mine, &e_local, 1, MPI_DOUBLE, MPI_SUM, world);
  return e_area_global + e_local + e_volume;
}

double FixRBCAreaVolume::compute_vector(int n)
{
  double e_local = 0.0;
  double t_mine[2] = {RbcsedTimers::areavolume_seconds, RbcsedTimers::wlcpow_seconds}, t_max[2];
  switch (n) {
    case 0: return e_area_global;
    case 1: MPI_Allreduce(&e_area_local_mine, &e_local, 1, MPI_DOUBLE, MPI_SUM, world); return e_local;
    case 2: return e_volume;
    case 3: return area_total;
    case 4: return volume_total;
    case 5: return dev_area;
    case 6: return dev_volume;
    case 7:
    case 8:
      MPI_Allreduce(t_mine, t_max, 2, MPI_DOUBLE, MPI_MAX, world);
      return t_max[n - 7];
  }
  return 0.0;
}
