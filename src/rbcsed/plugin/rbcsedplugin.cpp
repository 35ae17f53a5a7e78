/* Registration of the rbcsed LAMMPS styles (loaded with `plugin load build/rbcsedplugin.so`):
     bond_style rbc/wlcpow     WLC-POW in-plane spring of Fedosov et al. 2010 (+ optional membrane viscosity)
     fix rbc/areavolume        per-cell global area, local area and volume constraints (Fedosov et al. 2010)
     pair_style rbc/noslip     WCA + deterministic DPD-form friction: no-slip fluid-membrane coupling
     fix rbc/bounceback        bounce-back of fluid particles on the moving membrane triangles
     pair_style rbc/morris     Morris SPH fluid (the forces of sph/taitwater/morris in a cheaper loop) */
#include "lammpsplugin.h"

#include "bond_rbc_wlcpow.h"
#include "fix_rbc_areavolume.h"
#include "fix_rbc_bounceback.h"
#include "pair_rbc_morris.h"
#include "pair_rbc_noslip.h"
#include "rbcsed_timers.h"

using namespace LAMMPS_NS;

namespace RbcsedTimers {
double wlcpow_seconds = 0.0;
double areavolume_seconds = 0.0;
}

static Bond *wlcpow_creator(LAMMPS *lmp) { return new BondRBCWLCPOW(lmp); }
static Pair *noslip_creator(LAMMPS *lmp) { return new PairRBCNoSlip(lmp); }
static Pair *morris_creator(LAMMPS *lmp) { return new PairRBCMorris(lmp); }
static Fix *areavolume_creator(LAMMPS *lmp, int narg, char **arg)
{
  return new FixRBCAreaVolume(lmp, narg, arg);
}
static Fix *bounceback_creator(LAMMPS *lmp, int narg, char **arg)
{
  return new FixRBCBounceBack(lmp, narg, arg);
}

extern "C" void lammpsplugin_init(void *lmp, void *handle, void *regfunc)
{
  lammpsplugin_t plugin;
  lammpsplugin_regfunc register_plugin = (lammpsplugin_regfunc) regfunc;

  plugin.version = RBCSED_LAMMPS_VERSION;
  plugin.author = "rbcsed project";
  plugin.handle = handle;

  plugin.style = "bond";
  plugin.name = "rbc/wlcpow";
  plugin.info = "WLC-POW membrane spring (Fedosov 2010) with optional membrane viscosity";
  plugin.creator.v1 = (lammpsplugin_factory1 *) &wlcpow_creator;
  (*register_plugin)(&plugin, lmp);

  plugin.style = "fix";
  plugin.name = "rbc/areavolume";
  plugin.info = "per-cell area and volume constraints of an RBC membrane (Fedosov 2010)";
  plugin.creator.v2 = (lammpsplugin_factory2 *) &areavolume_creator;
  (*register_plugin)(&plugin, lmp);

  plugin.style = "fix";
  plugin.name = "rbc/bounceback";
  plugin.info = "bounce-back of fluid particles on moving membrane triangles (momentum to the 3 vertices)";
  plugin.creator.v2 = (lammpsplugin_factory2 *) &bounceback_creator;
  (*register_plugin)(&plugin, lmp);

  plugin.style = "pair";
  plugin.name = "rbc/noslip";
  plugin.info = "WCA repulsion + deterministic DPD-form friction (no-slip fluid-membrane coupling)";
  plugin.creator.v1 = (lammpsplugin_factory1 *) &noslip_creator;
  (*register_plugin)(&plugin, lmp);

  plugin.style = "pair";
  plugin.name = "rbc/morris";
  plugin.info = "Morris SPH fluid with the Tait equation of state: sph/taitwater/morris's forces, cheaper loop";
  plugin.creator.v1 = (lammpsplugin_factory1 *) &morris_creator;
  (*register_plugin)(&plugin, lmp);
}
