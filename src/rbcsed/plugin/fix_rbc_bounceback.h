/* fix ID fluidgroup rbc/bounceback [angletype T] [vertices moving|frozen] [position yes|no] [eps D]

   Bounce-back of fluid particles on moving membrane triangles: the membranes become impermeable at their own
   triangles, and the reflection reverses the particle's velocity relative to the membrane's local velocity (no-slip
   in the kinetic sense). The method of the field (Fedosov's group, uDeviceX, Mirheo: "mesh bouncers"), written
   here in LAMMPS idiom; the published description it follows is summarised in
   /work/shared/design/BOUNCE_BACK_NOTES.md.

   Triangles are the angles of the data file (angle_style zero), as for fix rbc/areavolume; the fluid particles are
   the fix group. Within one step every particle and every vertex moves on a straight line (velocity Verlet / fix
   sph: x(t + dt) = x(t) + dt v(t + dt/2)), so with s = (t - t0)/dt in [0, 1]

       x_p(s) = x_p0 + s dp,   a(s) = a0 + s da,  b(s) = ..., c(s) = ...
       f(s) = [(b - a) x (c - a)] . (x_p - a)        (cubic in s)

   is the particle's signed distance to the triangle's plane times twice the area. A particle crossed the triangle if
   f(0) f(1) < 0 and, at a root s* (taken in order of s over the monotone pieces of the cubic), its barycentric
   coordinates (w0, w1, w2) lie inside (>= -1e-9). The earliest such root over all triangles is the collision.

   Response (bounce-back): the triangle's material point at (w0, w1, w2) moves with u = sum_k w_k v_k; the particle's
   velocity becomes v' = 2 u - v, its position x' = x_c + (1 - s*) dt v' (x_c the collision point), i.e. it retraces
   its relative path on its own side; if x' is not at least eps on that side of the triangle at the end of the step
   it is placed at the material point + eps along the normal ("rescue", counted). The impulse dP = m_p (v' - v) is
   taken from the three vertices by barycentric weights, dv_k = -w_k dP / m_k, so total momentum is conserved
   exactly. With `vertices frozen` the vertices are static walls (v = 0, x fixed, never integrated): no vertex
   velocity changes, the impulse is only tallied.

   Order and parallel scheme. The fix acts in pre_force(): after initial_integrate and the step's communication, so
   ghost atoms carry the new positions and, with `comm_modify vel yes` (required), the half-step velocities. Every
   rank holds the global triangle list (vertex tags, gathered at setup), indexed by the tag of each triangle's first
   vertex. A triangle's images on a rank are found from every local/ghost image of its first vertex with the
   closest images of the other two. Each rank bounces only the particles it owns, against every triangle image it
   sees (the ghost cutoff must exceed the longest edge: same rule as the membrane's bonds).

   Detection cost (as LAMMPS's own neighbour lists). With `neigh_modify every 1 delay 0 check yes` no atom moves
   more than skin/2 from where it was at the last neighbour build, and local/ghost indices do not change in
   between. So, only when LAMMPS rebuilds its lists, the fix rebuilds the images, bins their swept boxes dilated by
   that drift bound into a grid (bins about one box wide), and gives every owned particle a pair list: the images
   whose dilated box meets its own dilated path box; no other image can meet its path before the next build.
   Every step then costs, per image of some list, its vertex a and plane normal (e1 x e2) at the start and end of
   the step, and per pair two dot products: the signed plane distances at both ends of the particle's path. Only a
   sign change costs the cubic and its root search. Bounced particles (later passes) search the grid of dilated
   boxes. With other neighbour settings all of it is rebuilt every step (correct, slower). Work arrays keep their
   capacity between steps.

   Vertex velocity changes of ghost vertices are summed onto their owners by a reverse communication of this fix;
   then a forward communication of this fix refreshes the ghost copies (position, velocity, vest) of exactly the
   atoms the fix changed. Both are sparse: only changed atoms travel, so a step with few bounces costs little
   communication. The SPH estimated velocity vest (used by the SPH pair styles) gets the same change as v.

   Options: angletype T (only triangles of angle type T), vertices moving (default) | frozen, position yes (default) |
   no (no position correction: a deliberately broken reflection that leaks, for tests), eps D (distance units, the
   rescue offset; default 1e-5).

   A bounce near a fold, or between two close membranes, can send the particle through another triangle on the rest
   of its step: the bounced particles are tested again on their reflected path (s > s*, not against the triangle
   just hit), up to 8 bounces per step; the 8th (a particle trapped in a narrow fold) ends the particle's step at
   the triangle's material point, eps on its own side, and is counted as "unresolved" (a diagnostic).

   Global vector (7): collisions this step, collisions since the fix was defined, rescues since then, the
   momentum given to the triangles since then (x, y, z; divided by the elapsed time it is the mean force of the fluid
   on a frozen wall), particles stopped at their 8th bounce in a step since then. */
#ifndef RBCSED_FIX_RBC_BOUNCEBACK_H
#define RBCSED_FIX_RBC_BOUNCEBACK_H

#include "fix.h"

#include <vector>

namespace LAMMPS_NS {

class FixRBCBounceBack : public Fix {
 public:
  FixRBCBounceBack(class LAMMPS *, int, char **);
  ~FixRBCBounceBack() override;
  int setmask() override;
  void init() override;
  void setup(int) override;
  void pre_force(int) override;
  double compute_vector(int) override;
  int pack_reverse_comm(int, int, double *) override;
  void unpack_reverse_comm(int, int *, double *) override;
  double memory_usage() override;

 protected:
  int angletype, frozen, correct_position;
  double eps;
  std::vector<tagint> tri_tags;  // 3 per triangle, all triangles of the system, sorted by first-vertex tag
  std::vector<int> tri_first;    // CSR by first-vertex tag: triangles tri_first[tag] .. tri_first[tag + 1] - 1
  int ntri_global;
  int nmax_dv, nmax_hit, nmax_flag;
  double **dv;                  // per local+ghost atom: vertex velocity change (reverse communicated)
  int *changed;                 // per local+ghost atom: 1 if the fix changed it this step (sparse comm)
  double *hit_s;                // per owned atom: earliest collision fraction s* in [0, 1], or 2 if none
  double *hit_w;                // per owned atom: barycentric coordinates (3) and the side at s = 0
  int *hit_j;                   // per owned atom: local indices of the 3 vertices of the hit triangle image
  double *s_lo;                 // per owned atom: the part s > s_lo of the path is tested (after a bounce: s*)
  int *last_img, *hit_img;      // per owned atom: triangle image of the last bounce, of the earliest collision
  double step_collisions, total_collisions, total_rescues, total_unresolved;
  double impulse_total[3];
  // this rank's tallies (summed over ranks lazily, in compute_vector)
  double mine_step, mine_collisions, mine_rescues, mine_unresolved, mine_impulse[3];
  bigint reduced_step;

  // triangle images on this rank, their grid and the particles' pair lists (rebuilt with the neighbour lists)
  std::vector<int> img;         // 3 local/ghost vertex indices each
  bigint img_built;             // neighbor->lastcall at the last rebuild (-1: never)
  int img_nall;                 // nlocal + nghost at the last rebuild
  int reuse;                    // 1: kept between neighbour builds (the neighbour settings bound the motion)
  std::vector<double> sbox;     // per image: swept box at the rebuild, dilated by the drift bound (lo[3], hi[3])
  std::vector<int> stamp;       // per image: last particle query that met it (dedupe over bins)
  int stamp_counter;
  double grid_lo[3], grid_inv[3];
  int grid_n[3];
  std::vector<int> grid_start, grid_item;  // CSR: images per bin of the dilated boxes
  std::vector<int> pair_start, pair_img;   // CSR: per owned particle, the images it may meet until the next build
  std::vector<int> needed;      // images in some pair list
  // per needed image, every step: vertex a at the start and at the end, the plane normals e1 x e2 at both
  static constexpr int GEO = 12;
  std::vector<double> geo;
  std::vector<int> cand, bounced;

  void gather_triangles();
  void grow_arrays();
  void build_images();
  void swept_box(int n, double dt, double *box) const;
  void rebuild(double dt);
  void bins_of(const double *lo, const double *hi, int *b0, int *b1) const;
  void step_geometry(double dt);
  void try_crossing(int i, int n, double dt);
  void detect(double dt, bool first);
  int bounce(int i, double dt, bool stop);
  void reduce_tallies();

 public:
  int pack_forward_comm(int, int *, double *, int, int *) override;
  void unpack_forward_comm(int, int, double *) override;
};

}    // namespace LAMMPS_NS

#endif
