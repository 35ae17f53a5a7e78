"""Plasma as a particle fluid in LAMMPS ``units micro``: SDPD (thermal) or Morris SPH (deterministic).

Two fluid kinds share one weakly compressible SPH discretisation (Lucy kernel of support ``h``, Tait equation of
state ``P = B ((rho/rho0)^7 - 1)``, ``B = c0^2 rho0 / 7``, density evolved by the continuity equation, ``fix sph``):

- ``"sdpd"``: ``pair_style sdpd/taitwater/isothermal`` (Espanol & Revenga 2003, Phys. Rev. E 67:026705), with the
  thermal fluctuations of the seed paper's fluid;
- ``"morris"``: ``pair_style sph/taitwater/morris`` (Morris, Fox & Zhu 1997, J. Comput. Phys. 136:214), the same
  fluid without noise, ~10x cheaper, the right tool for Stokes permeabilities.

:func:`plasma` turns physical inputs (viscosity, density, particle spacing, the largest expected velocity, the body
force, the flow length scale) into every number a LAMMPS input needs: particle mass, smoothing length, an artificial
sound speed that keeps density variations (Mach^2) below ``density_variation`` and a timestep that satisfies the
stability criteria of Morris et al. (1997), optionally capped by a membrane guard supplied by the caller.

Units: lengths um, times us, masses pg, densities pg/um^3 (= 1000 kg/m^3), dynamic viscosity pg/(um us) (= mPa s),
accelerations um/us^2.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

from rbcsed.core.constants import BODY_TEMPERATURE_K, PLASMA_DENSITY_PG_PER_UM3, PLASMA_VISCOSITY_PG_PER_UM_US
from rbcsed.core.errors import ParameterError, check_range
from rbcsed.core.units import kbt_micro

BODY_PLASMA = {"viscosity_pg_per_um_us": PLASMA_VISCOSITY_PG_PER_UM_US, "density_pg_per_um3": PLASMA_DENSITY_PG_PER_UM3,
               "temperature_K": BODY_TEMPERATURE_K}
"""Plasma at body temperature (rbcsed.core.constants: 1.2 mPa s, 1020.5 kg/m^3, 310 K) as :func:`plasma`'s keyword
arguments, for the validations and tests: ``plasma(kind, ..., **BODY_PLASMA)``. The scenes pass their own (the
config's viscosity over the time mapping S)."""

FLUID_KINDS = ("sdpd", "morris")
"""``sdpd`` = pair sdpd/taitwater/isothermal (thermal); ``morris`` = pair sph/taitwater/morris (deterministic)."""

PAIR_STYLES = {"sdpd": "sdpd/taitwater/isothermal", "morris": "sph/taitwater/morris"}

PLUGIN_PAIR_STYLES = {"morris": "rbc/morris"}
"""Plugin pair styles with the same forces as the mainline one of a kind (``FluidParameters.plugin_pair``): the
plugin's ``rbc/morris`` computes the forces, density and energy rates of ``sph/taitwater/morris`` to rounding
(tests/test_plugin_morris.py) in a cheaper loop. Usable only where the input loads the plugin
before its ``pair_style`` line (the scenes do, in their membrane block)."""

DEFAULT_SMOOTHING_RATIO = 3.0
"""Lucy-kernel support h in particle spacings. Measured with reverse Poiseuille flow (rbcsed.validation.poiseuille,
Morris, nz = 24 / 48): viscosity error -3.4 % / -2.5 % at h = 2.5 dx (LAMMPS_NOTES' value), -0.7 % / +0.5 % at
3.0 dx, -2.3 % / -0.8 % at 3.5 dx. Cost grows with the ~4/3 pi (h/dx)^3 neighbours (113 at 3.0 dx, 65 at 2.5 dx)."""

DEFAULT_DENSITY_VARIATION = 0.01
"""Allowed relative density variation delta = Ma^2 (Morris et al. 1997): Mach <= 0.1."""

MORRIS_SUPPORT_IN_SMOOTHING_LENGTHS = 3.0
"""Morris et al. (1997) state their timestep criteria for a smoothing length h_M whose kernel (quintic spline) has
support 3 h_M; our LAMMPS ``h`` is the kernel support, so the criteria use h_M = h / 3 (conservative; with c0 = 10
um/us and h = 2.5 um it gives dt = 0.021 us, inside the measured stable range 0.02-0.03 us of LAMMPS_NOTES)."""


def kinematic_viscosity_um2_per_us(viscosity_pg_per_um_us: float, density_pg_per_um3: float) -> float:
    """Kinematic viscosity nu = eta / rho (um^2/us); plasma: 1.2 / 1.0205 = 1.176 um^2/us.

    Parameters
    ----------
    viscosity_pg_per_um_us : float
        Dynamic viscosity eta (pg/(um us) = mPa s).
    density_pg_per_um3 : float
        Mass density rho (pg/um^3 = 1000 kg/m^3).

    Returns
    -------
    float
        nu (um^2/us).
    """
    return viscosity_pg_per_um_us / density_pg_per_um3


def thermal_velocity_um_per_us(particle_mass_pg: float, temperature_K: float) -> float:
    """One-component thermal velocity sqrt(kB T / m) of a fluid particle (equipartition).

    Parameters
    ----------
    particle_mass_pg : float
        Particle mass m (pg).
    temperature_K : float
        Temperature T (K).

    Returns
    -------
    float
        sqrt(kB T / m) (um/us).
    """
    return math.sqrt(kbt_micro(temperature_K) / particle_mass_pg)


def artificial_sound_speed_um_per_us(
    max_velocity_um_per_us: float,
    kinematic_viscosity_um2_per_us: float,
    length_scale_um: float,
    body_acceleration_um_per_us2: float,
    density_variation: float = DEFAULT_DENSITY_VARIATION,
) -> float:
    """Artificial sound speed of weakly compressible SPH, Morris, Fox & Zhu (1997), J. Comput. Phys. 136:214
    (their choice of the speed of sound, Sec. 2):

        c^2 = max( V^2 / delta,  nu V / (L delta),  F L / delta )

    V the largest flow velocity, L the length scale of the flow, F the body acceleration, delta the allowed relative
    density variation (delta = 0.01 <-> Mach number V/c <= 0.1). The first term bounds the Mach number, the second
    the density variation driven by viscous stresses (creeping flow), the third hydrostatic compression.

    Parameters
    ----------
    max_velocity_um_per_us : float
        V, the largest flow velocity (um/us).
    kinematic_viscosity_um2_per_us : float
        nu (um^2/us).
    length_scale_um : float
        L, the length scale of the flow (um).
    body_acceleration_um_per_us2 : float
        F, the body acceleration (um/us^2); its magnitude is used.
    density_variation : float, default DEFAULT_DENSITY_VARIATION
        delta, the allowed relative density variation (0.01).

    Returns
    -------
    float
        The sound speed c (um/us).
    """
    d = density_variation
    c2 = max(
        max_velocity_um_per_us**2 / d,
        kinematic_viscosity_um2_per_us * max_velocity_um_per_us / (length_scale_um * d),
        abs(body_acceleration_um_per_us2) * length_scale_um / d,
    )
    return math.sqrt(c2)


def timestep_limits_us(
    smoothing_length_um: float,
    sound_speed_um_per_us: float,
    kinematic_viscosity_um2_per_us: float,
    body_acceleration_um_per_us2: float,
) -> dict:
    """Stability limits of the explicit SPH integration, Morris, Fox & Zhu (1997) (their timestep conditions):

        dt_cfl   = 0.25 h_M / c            (sound, Courant-Friedrichs-Lewy)
        dt_visc  = 0.125 h_M^2 / nu        (viscous diffusion)
        dt_force = 0.25 sqrt(h_M / |F|)    (body force)

    with h_M = h / 3 the smoothing length of their criteria (see MORRIS_SUPPORT_IN_SMOOTHING_LENGTHS), ``h`` the
    LAMMPS kernel cutoff. Returns ``{criterion: dt_us}``.

    Parameters
    ----------
    smoothing_length_um : float
        h, the LAMMPS kernel support (um).
    sound_speed_um_per_us : float
        c (um/us).
    kinematic_viscosity_um2_per_us : float
        nu (um^2/us).
    body_acceleration_um_per_us2 : float
        F (um/us^2); 0 leaves out the body-force limit.

    Returns
    -------
    dict
        ``{"cfl": dt, "viscous": dt}`` plus ``"body_force": dt`` for a non-zero F; every dt in us.
    """
    h_m = smoothing_length_um / MORRIS_SUPPORT_IN_SMOOTHING_LENGTHS
    limits = {
        "cfl": 0.25 * h_m / sound_speed_um_per_us,
        "viscous": 0.125 * h_m**2 / kinematic_viscosity_um2_per_us,
    }
    if body_acceleration_um_per_us2:
        limits["body_force"] = 0.25 * math.sqrt(h_m / abs(body_acceleration_um_per_us2))
    return limits


@dataclass(frozen=True)
class FluidParameters:
    """Everything a LAMMPS input needs for the plasma particles (units micro)."""

    kind: str
    spacing_um: float
    density_pg_per_um3: float
    viscosity_pg_per_um_us: float
    smoothing_length_um: float
    sound_speed_um_per_us: float
    dt_us: float
    temperature_K: float
    particle_mass_pg: float
    max_velocity_um_per_us: float
    body_acceleration_um_per_us2: float
    seed: int
    dt_limits_us: dict = field(default_factory=dict)
    dt_limited_by: str = ""
    plugin_pair: bool = False
    """True: the plugin's pair style of the same forces where there is one (:data:`PLUGIN_PAIR_STYLES`)."""

    @property
    def pair_style(self) -> str:
        """The LAMMPS pair style name of this fluid kind (the plugin's, with ``plugin_pair``, where it has one)."""
        if self.plugin_pair and self.kind in PLUGIN_PAIR_STYLES:
            return PLUGIN_PAIR_STYLES[self.kind]
        return PAIR_STYLES[self.kind]

    @property
    def pair_style_args(self) -> str:
        """What follows ``pair_style`` (or goes into a ``hybrid/overlay`` line) for this fluid."""
        if self.kind == "sdpd":
            return f"{self.pair_style} {self.temperature_K!r} {self.viscosity_pg_per_um_us!r} {self.seed}"
        return self.pair_style

    @property
    def kinematic_viscosity_um2_per_us(self) -> float:
        """nu = eta / rho (um^2/us)."""
        return kinematic_viscosity_um2_per_us(self.viscosity_pg_per_um_us, self.density_pg_per_um3)

    @property
    def mach_number(self) -> float:
        """Mach number of the largest expected velocity, V / c."""
        return self.max_velocity_um_per_us / self.sound_speed_um_per_us

    def template_params(self) -> dict:
        """The dict the LAMMPS templates read as ``fluid`` (``lammps_inputs/blocks/fluid.lmp.j2``)."""
        d = asdict(self)
        d["pair_style"] = self.pair_style
        d["pair_style_args"] = self.pair_style_args
        return d


def check_fluid_kind(kind: str) -> str:
    """Check a fluid kind.

    Parameters
    ----------
    kind : str
        ``"sdpd"`` or ``"morris"`` (:data:`FLUID_KINDS`).

    Returns
    -------
    str
        ``kind``, unchanged.

    Raises
    ------
    ParameterError
        If ``kind`` is not one of :data:`FLUID_KINDS` (reported as ``fluid``).
    """
    if kind not in FLUID_KINDS:
        raise ParameterError("fluid", kind, f"must be one of {', '.join(FLUID_KINDS)}")
    return kind


def plasma(
    kind: str = "morris",
    *,
    spacing_um: float,
    smoothing_ratio: float = DEFAULT_SMOOTHING_RATIO,
    max_velocity_um_per_us: float,
    length_scale_um: float | None = None,
    body_acceleration_um_per_us2: float,
    viscosity_pg_per_um_us: float,
    density_pg_per_um3: float,
    temperature_K: float,
    density_variation: float = DEFAULT_DENSITY_VARIATION,
    sound_speed_um_per_us: float | None = None,
    dt_us: float | None = None,
    membrane_dt_guard_us: float | None = None,
    seed: int = 4928459,
) -> FluidParameters:
    """Plasma fluid parameters for LAMMPS ``units micro``, from the fluid's properties in units micro.

    The sound speed follows Morris et al. (1997) from ``max_velocity_um_per_us`` (for SDPD the one-component thermal
    velocity sqrt(kB T/m) is added), the length scale (default 10 spacings) and the body acceleration, unless given.
    The timestep is the smallest Morris limit (:func:`timestep_limits_us`) and the membrane guard; a user-set
    ``dt_us`` above any of them raises :class:`ParameterError` naming both numbers. All checks happen here, before
    any LAMMPS run. The plasma of the scenes and validations is
    :data:`rbcsed.core.constants.PLASMA_VISCOSITY_PG_PER_UM_US` and
    :data:`rbcsed.core.constants.PLASMA_DENSITY_PG_PER_UM3` at :data:`rbcsed.core.constants.BODY_TEMPERATURE_K`;
    SI values convert with :mod:`rbcsed.core.units` (``PA_S_TO_MICRO_VISCOSITY``, ``KG_PER_M3_TO_MICRO_DENSITY``).

    Parameters
    ----------
    kind : str, default "morris"
        ``"morris"`` (deterministic SPH) or ``"sdpd"`` (thermal).
    spacing_um : float
        Particle spacing dx (um), > 0; the particle mass is rho dx^3.
    smoothing_ratio : float, default DEFAULT_SMOOTHING_RATIO
        Kernel support h in spacings (3.0), in [1.5, 5].
    max_velocity_um_per_us : float
        Largest expected flow velocity V (um/us), > 0; it sets the sound speed and timestep only.
    length_scale_um : float, optional
        Length scale of the flow (um), > 0; default 10 spacings.
    body_acceleration_um_per_us2 : float
        Body force per mass (um/us^2), either sign; 0 for none.
    viscosity_pg_per_um_us : float
        Dynamic viscosity eta (pg/(um us) = mPa s), > 0; plasma 1.2.
    density_pg_per_um3 : float
        Density rho0 (pg/um^3 = 1000 kg/m^3), > 0; plasma 1.0205.
    temperature_K : float
        Temperature (K), > 0: the SDPD noise and thermal velocity (body temperature 310 K).
    density_variation : float, default DEFAULT_DENSITY_VARIATION
        Allowed relative density variation delta, in (0, 0.05].
    sound_speed_um_per_us : float, optional
        Sound speed c0 (um/us); at least the automatic value, which is the default.
    dt_us : float, optional
        Timestep (us), > 0 and at most the smallest limit; default that limit.
    membrane_dt_guard_us : float, optional
        The membrane timestep guard (us), > 0, added to the limits as ``"membrane_guard"``.
    seed : int, default 4928459
        Random seed of ``pair sdpd/taitwater/isothermal`` (used by the ``sdpd`` kind only).

    Returns
    -------
    FluidParameters
        The LAMMPS numbers (units micro), with every timestep limit in ``dt_limits_us`` and the one that set the
        timestep in ``dt_limited_by`` (``"user"`` when ``dt_us`` is given).

    Raises
    ------
    ParameterError
        If ``kind`` is unknown, an input is outside its range, ``sound_speed_um_per_us`` is below the automatic
        value, or ``dt_us`` exceeds the smallest limit.
    """
    check_fluid_kind(kind)
    spacing_um = check_range("spacing_um", spacing_um, 0.0, None, low_inclusive=False, unit="um")
    smoothing_ratio = check_range("smoothing_ratio", smoothing_ratio, 1.5, 5.0)
    max_velocity_um_per_us = check_range("max_velocity_um_per_us", max_velocity_um_per_us, 0.0, None,
                                         low_inclusive=False, unit="um/us")
    viscosity_pg_per_um_us = check_range("viscosity_pg_per_um_us", viscosity_pg_per_um_us, 0.0, None,
                                         low_inclusive=False, unit="pg/(um us)")
    density_pg_per_um3 = check_range("density_pg_per_um3", density_pg_per_um3, 0.0, None, low_inclusive=False,
                                     unit="pg/um^3")
    temperature_K = check_range("temperature_K", temperature_K, 0.0, None, low_inclusive=False, unit="K")
    density_variation = check_range("density_variation", density_variation, 0.0, 0.05, low_inclusive=False)
    body_acceleration_um_per_us2 = check_range("body_acceleration_um_per_us2", body_acceleration_um_per_us2)
    length_scale_um = 10.0 * spacing_um if length_scale_um is None else check_range(
        "length_scale_um", length_scale_um, 0.0, None, low_inclusive=False, unit="um")

    rho = density_pg_per_um3
    eta = viscosity_pg_per_um_us
    nu = kinematic_viscosity_um2_per_us(eta, rho)
    mass = rho * spacing_um**3
    h = smoothing_ratio * spacing_um

    velocity = max_velocity_um_per_us
    if kind == "sdpd":
        velocity += thermal_velocity_um_per_us(mass, temperature_K)
    c_auto = artificial_sound_speed_um_per_us(velocity, nu, length_scale_um, body_acceleration_um_per_us2,
                                              density_variation)
    if sound_speed_um_per_us is None:
        c0 = c_auto
    else:
        c0 = check_range("sound_speed_um_per_us", sound_speed_um_per_us, c_auto, None, unit="um/us")

    limits = timestep_limits_us(h, c0, nu, body_acceleration_um_per_us2)
    if membrane_dt_guard_us is not None:
        limits["membrane_guard"] = check_range("membrane_dt_guard_us", membrane_dt_guard_us, 0.0, None,
                                               low_inclusive=False, unit="us")
    limited_by = min(limits, key=limits.get)
    dt_max = limits[limited_by]
    if dt_us is None:
        dt = dt_max
    else:
        dt = check_range("dt_us", dt_us, 0.0, None, low_inclusive=False, unit="us")
        if dt > dt_max:
            raise ParameterError(
                "dt_us", dt_us,
                f"must be <= {dt_max:.4g} us, the {limited_by.replace('_', ' ')} limit "
                f"({', '.join(f'{k} {v:.4g} us' for k, v in sorted(limits.items()))})",
            )
    return FluidParameters(
        kind=kind,
        spacing_um=spacing_um,
        density_pg_per_um3=rho,
        viscosity_pg_per_um_us=eta,
        smoothing_length_um=h,
        sound_speed_um_per_us=c0,
        dt_us=dt,
        temperature_K=temperature_K,
        particle_mass_pg=mass,
        max_velocity_um_per_us=max_velocity_um_per_us,
        body_acceleration_um_per_us2=body_acceleration_um_per_us2,
        seed=int(seed),
        dt_limits_us=limits,
        dt_limited_by=limited_by if dt_us is None else "user",
    )


# --- fluid-membrane coupling ---------------------------------------------------------------------------------------

def lucy_kernel_gradient_over_r(r_um: float, h_um: float) -> float:
    """(1/r) dW/dr of the 3-d Lucy kernel W = 105/(16 pi h^3) (1 + 3r/h)(1 - r/h)^3 (r < h).

    That is -315/(4 pi h^5) (1 - r/h)^2, the ``wfd`` of LAMMPS's pair sph/taitwater/morris and
    sdpd/taitwater/isothermal.

    Parameters
    ----------
    r_um : float
        Distance r (um).
    h_um : float
        Kernel support h (um).

    Returns
    -------
    float
        (1/r) dW/dr (1/um^5), <= 0; 0 for r >= h.
    """
    if r_um >= h_um:
        return 0.0
    return -315.0 / (4.0 * math.pi * h_um**5) * (1.0 - r_um / h_um) ** 2


@dataclass(frozen=True)
class CouplingParameters:
    """Fluid-membrane coupling for ``lammps_inputs/blocks/coupling.lmp.j2`` (units micro)."""

    fluid_types: str
    membrane_types: str
    wca_epsilon: float
    wca_sigma_um: float
    wca_cutoff_um: float
    dpd_gamma: float
    dpd_cutoff_um: float
    temperature_K: float
    seed: int
    plugin_style: bool = False
    """True: one pass of the plugin's ``pair_style rbc/noslip`` (WCA + friction, no random numbers; only for
    temperature 0, i.e. the Morris fluid). False: mainline ``lj/cut`` + ``dpd/tstat`` (needed for the thermal SDPD
    fluid: the friction's matching noise). Both give the same forces (tests/test_fluid_coupling.py); rbc/noslip costs
    ~1/3 of the pair (benchmarks/scene_speed.py, docs/scenes.md "Speed")."""
    bounceback_group: str = ""
    """Non-empty (``method="bounceback"``): the fluid group that the plugin's ``fix rbc/bounceback`` reflects off
    the membrane triangles (``blocks/coupling.lmp.j2`` adds the fix)."""
    separate_fluids: str = ""
    """With bounce-back: the "I J" plasma and cytoplasm types that do not interact by SPH across the membrane (the
    template writes ``pair_coeff I J none`` after the fluid block)."""
    fluid_exclusion_um: float = 0.0
    """With bounce-back: lattice sites closer than this to a membrane vertex are left empty when a scene is
    composed (the skin coupling's is rbcsed.pipeline.scene.compose.FLUID_EXCLUSION_PER_SIGMA x sigma)."""

    @property
    def pair_style_args(self) -> str:
        """Sub-styles for the scene's ``pair_style hybrid/overlay`` line (global cutoffs; per-pair ones in coeffs).
        With :attr:`plugin_style` the plugin must be loaded (``plugin load``) before that line."""
        if self.plugin_style:
            return f"rbc/noslip {max(self.wca_cutoff_um, self.dpd_cutoff_um)!r}"
        return (f"lj/cut {self.wca_cutoff_um!r} "
                f"dpd/tstat {self.temperature_K!r} {self.temperature_K!r} {self.dpd_cutoff_um!r} {self.seed}")

    def template_params(self) -> dict:
        d = asdict(self)
        d["pair_style_args"] = self.pair_style_args
        return d


WCA_SIGMA_PER_EDGE = 0.75
"""Fluid-membrane WCA sigma in mean membrane edges. A fluid particle crossing a triangle of edge l passes within
l / sqrt(3) of its corners, so every triangle is a barrier if the WCA range 2^(1/6) sigma exceeds l_max / sqrt(3);
the project's cell meshes (:func:`rbcsed.components.mesh.biconcave_mesh`) have l_max <= 1.32 mean edge, i.e.
sigma >= 0.68 mean edge (the cell-cell contact's rule, rbcsed.pipeline.scene.compose.CONTACT_SIGMA_PER_EDGE = 0.75).
Validated (docs/fluid.md): with sigma = 0.75 edge the no-slip surface of a membrane sphere sits at the fluid's
volume-rule surface and k/a^2 is within 4.3 % of Zick & Homsy; with sigma = 1 edge the fluid stays farther out and
the same friction rule leaves +16 %."""

GAMMA_RULES = ("slip_length", "pair_at_dx", "volume_integral")
"""Friction rules of :func:`coupling_parameters` (see its docstring)."""

SLIP_LENGTH_PER_SPACING = 0.25
"""Target Navier slip length b of the ``slip_length`` friction rule, in fluid spacings (b = 0.25 dx)."""


def dpd_tangential_friction_integral_um3(gap_um: float, cutoff_um: float) -> float:
    """I(z0, rc) = int_{z > z0, r < rc} (1 - r/rc)^2 (x/r)^2 dV (um^3): the dpd/tstat friction that a point (vertex)
    at the origin exerts on a uniform fluid half space z > z0 moving along x, per unit gamma and fluid number density.
    With the dissipative force -gamma w(r)^2 (e.v) e only the projection (x/r)^2 of the velocity acts along x;
    averaged over azimuth it is sin^2(theta)/2, and in spherical coordinates (mu = cos theta)

        I = pi int_{z0}^{rc} (1 - r/rc)^2 r^2 (2/3 - z0/r + z0^3/(3 r^3)) dr.

    Parameters
    ----------
    gap_um : float
        z0, the distance of the fluid half space from the vertex (um).
    cutoff_um : float
        rc, the friction cutoff (um).

    Returns
    -------
    float
        I (um^3), by numerical quadrature; 0 when z0 >= rc.
    """
    from scipy.integrate import quad

    z0, rc = gap_um, cutoff_um
    if z0 >= rc:
        return 0.0
    value, _ = quad(lambda r: (1.0 - r / rc) ** 2 * r * r * (2.0 / 3.0 - z0 / r + z0**3 / (3.0 * r**3)), z0, rc)
    return math.pi * value


COUPLING_STABILITY_FRACTION = 0.75
"""The coupling's timestep limit is this fraction of the explicit-friction stability edge dt * rate = 2, i.e.
dt * rate_max <= 1.5. Measured on the demo scene (162-vertex cells, phi 0.45, Morris, 2 ranks): dt 0.0335 and
0.040 us (dt * rate_max = 2.0 and 2.4) ran 4000 steps healthy, dt 0.050 (3.0) blew up at step 116; the limit
(0.025 us there) keeps a factor 1.6-2 from that edge."""


def coupling_friction_rates_per_us(coupling: CouplingParameters, fluid: FluidParameters, *, membrane_edge_um: float,
                                   vertex_mass_pg: float) -> dict:
    """Largest relaxation rates (1/us) of the dpd/tstat friction: the explicit integrator (velocity Verlet) damps a
    velocity by a factor |1 - dt rate| per step, so it is unstable for dt rate > 2.

    - fluid particle squeezed between two membranes, both at its closest approach z0 = WCA sigma: it feels
      gamma w(r)^2 from every vertex within rc, sum_j w^2 = 2 n_v S with S = int_{z0}^{rc} (1 - r/rc)^2 2 pi r dr
      (a plane of vertices of areal density n_v = 2 / (sqrt(3) l^2)), rate = gamma 2 n_v S / m_fluid;
    - membrane vertex with fluid on both sides (plasma outside, cytoplasm inside) from z0 on: sum_j w^2 =
      2 n_f J, J = int_{z0}^{rc} (1 - r/rc)^2 2 pi r (r - z0) dr (the sphere of radius r beyond the plane z = z0),
      n_f = 1 / dx^3, rate = gamma 2 n_f J / m_vertex.
    Both are worst cases (a fluid particle rarely touches two membranes at once), so the measured stability edge
    lies above dt x rate = 2 (see ``COUPLING_STABILITY_FRACTION``).

    Parameters
    ----------
    coupling : CouplingParameters
        The coupling (friction gamma in pg/us, cutoff rc and WCA sigma z0 in um).
    fluid : FluidParameters
        The fluid (spacing dx, particle mass).
    membrane_edge_um : float
        Mean membrane edge l (um), > 0.
    vertex_mass_pg : float
        Membrane vertex mass (pg), > 0.

    Returns
    -------
    dict
        ``{"fluid": rate, "vertex": rate}`` (1/us); both 0 when z0 >= rc.

    Raises
    ------
    ParameterError
        If ``membrane_edge_um`` or ``vertex_mass_pg`` is not > 0.
    """
    from scipy.integrate import quad

    edge = check_range("membrane_edge_um", membrane_edge_um, 0.0, None, low_inclusive=False, unit="um")
    m_v = check_range("vertex_mass_pg", vertex_mass_pg, 0.0, None, low_inclusive=False, unit="pg")
    rc, z0 = coupling.dpd_cutoff_um, coupling.wca_sigma_um
    if z0 >= rc:
        return {"fluid": 0.0, "vertex": 0.0}
    s_int, _ = quad(lambda r: (1.0 - r / rc) ** 2 * 2.0 * math.pi * r, z0, rc)
    j_int, _ = quad(lambda r: (1.0 - r / rc) ** 2 * 2.0 * math.pi * r * (r - z0), z0, rc)
    n_v = 2.0 / (math.sqrt(3.0) * edge * edge)
    n_f = 1.0 / fluid.spacing_um**3
    return {"fluid": coupling.dpd_gamma * 2.0 * n_v * s_int / fluid.particle_mass_pg,
            "vertex": coupling.dpd_gamma * 2.0 * n_f * j_int / m_v}


def coupling_timestep_limit_us(coupling: CouplingParameters, fluid: FluidParameters, *, membrane_edge_um: float,
                               vertex_mass_pg: float) -> float:
    """dt <= COUPLING_STABILITY_FRACTION x 2 / (largest friction rate) (:func:`coupling_friction_rates_per_us`).

    Parameters
    ----------
    coupling : CouplingParameters
        The coupling.
    fluid : FluidParameters
        The fluid.
    membrane_edge_um : float
        Mean membrane edge (um), > 0.
    vertex_mass_pg : float
        Membrane vertex mass (pg), > 0.

    Returns
    -------
    float
        The timestep limit (us); ``math.inf`` when there is no friction.

    Raises
    ------
    ParameterError
        If ``membrane_edge_um`` or ``vertex_mass_pg`` is not > 0.
    """
    rates = coupling_friction_rates_per_us(coupling, fluid, membrane_edge_um=membrane_edge_um,
                                           vertex_mass_pg=vertex_mass_pg)
    rate = max(rates.values())
    return math.inf if rate <= 0.0 else COUPLING_STABILITY_FRACTION * 2.0 / rate


COUPLING_METHODS = ("skin", "bounceback")
"""``skin``: WCA skin + friction (the fluid stays ~1 sigma outside the vertices); ``bounceback``: the plugin's fix
rbc/bounceback on the triangles + a thin WCA core + short-range friction (docs/fluid.md)."""

BOUNCEBACK_WCA_SIGMA_PER_SPACING = 0.2
"""Bounce-back coupling: WCA sigma in fluid spacings, a numerical core only (impermeability is the fix's)."""

BOUNCEBACK_FRICTION_CUTOFF_PER_SPACING = 2.0
"""Bounce-back coupling: friction cutoff in fluid spacings. Measured on the SC shell array at phi 0.125, 12 spacings
(rbcsed.validation.coupling_shells.measure_bounceback_shell, slip-length rule, sigma 0.2 dx): k/a^2(R_v) +21 % at
rc = 1.5 dx, +1.3 % at 2 dx; with SPH across the membrane -33 % at rc = h = 3 dx. Chosen at that one case; the other
phi and the flat-membrane slip length are the validation (docs/fluid.md)."""

BOUNCEBACK_LATTICE_GAP_PER_SPACING = 0.35
"""Bounce-back coupling: lattice sites within this many spacings of a vertex, a triangle centroid or an edge
midpoint are left empty when a scene is composed (rbcsed.pipeline.scene.compose.fluid_lattice with faces). The scene
minimises the membrane energy with the fluid held still before the run (no bounce-back during a minimisation):
from the vertices only, 0.25 dx let the relaxing membranes of a phi 0.2 scene sweep over 2 of 2674 plasma sites and
0.5 dx over 1 of 2256 (2 ranks). The SPH fluid does not close such a gap (its density follows the continuity
equation): 0.5 dx from vertices and faces leaves k/a^2 of the SC shell array +8.5 % high, 0.35 dx +1.3 % (the same
sites as the radial 0.25 dx gap of rbcsed.validation.coupling_shells)."""


def coupling_parameters(fluid: FluidParameters, *, fluid_types: str, membrane_types: str, membrane_edge_um: float,
                        wca_sigma_um: float | None = None, dpd_cutoff_um: float | None = None,
                        gamma_rule: str = "slip_length", slip_length_um: float | None = None,
                        seed: int = 8812, method: str = "skin", bounceback_group: str = "fluid",
                        separate_fluids: str = "") -> CouplingParameters:
    """No-slip, impermeable coupling between fluid particles and membrane vertices (documented rules, not fits):

    - WCA sigma = ``WCA_SIGMA_PER_EDGE`` = 0.75 mean edge lengths (default): a fluid particle crossing the middle of
      a mean triangle comes within edge/sqrt(3) = 0.77 sigma of its three vertices (WCA energy ~70 epsilon), and the
      WCA range 2^(1/6) sigma = 0.84 edge covers the centre of the longest triangles (l_max <= 1.32 edge).
      The scene leaves no fluid site within 1.05 sigma of a vertex (rbcsed.pipeline.scene.compose), so sigma also
      sets how far out the fluid -- and the cell's no-slip surface -- lies.
    - WCA epsilon = rho0 c0^2 dx^3, the fluid's own pressure-energy scale per particle (7 B dx^3), so that the
      wall resists the pressure variations that the fluid can build.
    - DPD friction (pair dpd/tstat, F = -gamma w(r)^2 (e.v) e, w = 1 - r/rc), cutoff rc = ``dpd_cutoff_um``
      (default: the kernel support h), friction by ``gamma_rule``:

      * ``"slip_length"`` (default): gamma such that a flat membrane has the Navier slip length
        b = ``slip_length_um`` (default ``SLIP_LENGTH_PER_SPACING`` dx = 0.25 dx). Fluid slipping at u_s over a
        membrane of n_v vertices per area feels the tangential stress lambda u_s with
        lambda = n_v n_f gamma I(z0, rc) (:func:`dpd_tangential_friction_integral_um3`; n_f = 1/dx^3 the fluid
        number density, z0 = sigma the fluid's closest approach (set by the WCA core), n_v = 2 / (sqrt(3) l^2) for an
        equilateral mesh of edge l); Navier's condition eta du/dn = lambda u_s, u_s = b du/dn, gives
        gamma = eta / (b n_v n_f I(z0, rc)). (Choosing the membrane-fluid friction from shear flow past a flat wall
        of vertices is also done by Fedosov, Caswell & Karniadakis 2010, Biophys. J. 98:2215.) Only the Morris
        fluid was validated; for SDPD the same gamma carries the matching noise sqrt(2 kB T gamma).
      * ``"pair_at_dx"`` (the rule before the validation; nearly free slip, see docs/fluid.md): gamma w(dx)^2 =
        the Morris SPH pair friction 2 eta V_i V_j |(1/r) dW/dr| (pg/us) of two fluid particles at r = dx, so a
        vertex drags its neighbouring fluid as a fluid particle would (needs rc > dx);
      * ``"volume_integral"``: gamma = gamma_h (h / rc)^3, gamma_h the ``pair_at_dx`` value at rc = h: the friction
        a vertex exerts on the fluid around it, gamma n int_0^rc 4 pi r^2 w(r)^2 dr = gamma n 4 pi rc^3 / 30 for
        fluid number density n, is the same for every cutoff.

      Validated on SC arrays of membrane spheres against Zick & Homsy (1982) (:mod:`rbcsed.validation.coupling_shells`,
      docs/fluid.md "Fluid-membrane coupling, validated").
    - temperature: the fluid's for SDPD (fluctuation-dissipation), 0 (friction only) for the Morris fluid.
    - LAMMPS form: for the Morris fluid the plugin's ``pair_style rbc/noslip`` (the same WCA + friction forces in one
      pass without random numbers); for SDPD ``lj/cut`` + ``dpd/tstat`` (see :class:`CouplingParameters`).

    ``method="bounceback"`` (the scenes' default, fluid.coupling): impermeability from the plugin's fix
    rbc/bounceback on the membrane triangles (group ``bounceback_group``), so the WCA is only a numerical core,
    sigma = ``BOUNCEBACK_WCA_SIGMA_PER_SPACING`` dx, the friction cutoff ``BOUNCEBACK_FRICTION_CUTOFF_PER_SPACING``
    dx with the same slip-length rule (z0 = sigma), plasma and cytoplasm (``separate_fluids`` "I J") do not interact
    by SPH across the membrane, and the lattice leaves sites within ``BOUNCEBACK_LATTICE_GAP_PER_SPACING`` dx of a
    vertex empty. Validated: SC shell arrays within 5 % of Zick & Homsy with a = the vertex radius, flat-membrane
    slip length -0.09 to -0.04 dx (docs/fluid.md "Bounce-back coupling").

    Parameters
    ----------
    fluid : FluidParameters
        The fluid (:func:`plasma`).
    fluid_types : str
        LAMMPS type range of the fluid particles, e.g. ``"1"`` or ``"1*2"``.
    membrane_types : str
        LAMMPS type range of the membrane vertices, e.g. ``"2*3"``.
    membrane_edge_um : float
        Mean membrane edge l (um), > 0.
    wca_sigma_um : float, optional
        WCA sigma (um), > 0; default ``WCA_SIGMA_PER_EDGE`` x l (``skin``) or
        ``BOUNCEBACK_WCA_SIGMA_PER_SPACING`` x dx (``bounceback``).
    dpd_cutoff_um : float, optional
        Friction cutoff rc (um), in (0, h]; default h (``skin``) or ``BOUNCEBACK_FRICTION_CUTOFF_PER_SPACING`` x dx
        (``bounceback``).
    gamma_rule : str, default "slip_length"
        One of :data:`GAMMA_RULES`.
    slip_length_um : float, optional
        Target slip length b (um), > 0, of the ``slip_length`` rule; default ``SLIP_LENGTH_PER_SPACING`` x dx.
    seed : int, default 8812
        Random seed of ``pair dpd/tstat`` (the SDPD form; rbc/noslip draws no random numbers).
    method : str, default "skin"
        ``"skin"`` or ``"bounceback"`` (:data:`COUPLING_METHODS`).
    bounceback_group : str, default "fluid"
        LAMMPS group reflected by ``fix rbc/bounceback`` (``bounceback`` only).
    separate_fluids : str, default ""
        The "I J" plasma and cytoplasm types kept from interacting by SPH (``bounceback`` only).

    Returns
    -------
    CouplingParameters
        The coupling (units micro): WCA epsilon (pg um^2/us^2), sigma and cutoff (um), friction gamma (pg/us) and
        cutoff (um), temperature (K).

    Raises
    ------
    ParameterError
        If ``method`` or ``gamma_rule`` is unknown, a length is not > 0, ``dpd_cutoff_um`` exceeds h, or the
        cutoff leaves no friction: ``pair_at_dx`` with rc <= dx, ``slip_length`` with rc <= sigma.
    """
    if method not in COUPLING_METHODS:
        raise ParameterError("method", method, f"must be one of {', '.join(COUPLING_METHODS)}")
    edge = check_range("membrane_edge_um", membrane_edge_um, 0.0, None, low_inclusive=False, unit="um")
    if method == "bounceback":
        if wca_sigma_um is None:
            wca_sigma_um = BOUNCEBACK_WCA_SIGMA_PER_SPACING * fluid.spacing_um
        if dpd_cutoff_um is None:
            dpd_cutoff_um = BOUNCEBACK_FRICTION_CUTOFF_PER_SPACING * fluid.spacing_um
    sigma = WCA_SIGMA_PER_EDGE * edge if wca_sigma_um is None else check_range(
        "wca_sigma_um", wca_sigma_um, 0.0, None, low_inclusive=False, unit="um")
    if gamma_rule not in GAMMA_RULES:
        raise ParameterError("gamma_rule", gamma_rule, f"must be one of {', '.join(GAMMA_RULES)}")
    dx = fluid.spacing_um
    h = fluid.smoothing_length_um
    rc = h if dpd_cutoff_um is None else check_range("dpd_cutoff_um", dpd_cutoff_um, 0.0, h, low_inclusive=False,
                                                     unit="um")
    volume = dx**3
    pair_friction = 2.0 * fluid.viscosity_pg_per_um_us * volume * volume * abs(lucy_kernel_gradient_over_r(dx, h))
    if gamma_rule == "pair_at_dx":
        if rc <= dx:
            raise ParameterError("dpd_cutoff_um", rc, f"must be > the spacing {dx} um with gamma_rule pair_at_dx "
                                                      f"(w(dx) = 1 - dx/rc vanishes); use volume_integral")
        gamma = pair_friction / (1.0 - dx / rc) ** 2
    elif gamma_rule == "volume_integral":
        gamma = pair_friction / (1.0 - dx / h) ** 2 * (h / rc) ** 3
    else:
        b = SLIP_LENGTH_PER_SPACING * dx if slip_length_um is None else check_range(
            "slip_length_um", slip_length_um, 0.0, None, low_inclusive=False, unit="um")
        integral = dpd_tangential_friction_integral_um3(sigma, rc)
        if integral <= 0.0:
            raise ParameterError("dpd_cutoff_um", rc, f"must be > the WCA sigma {sigma:.4g} um (no fluid within reach "
                                                      f"of the friction)")
        n_vertices_per_um2 = 2.0 / (math.sqrt(3.0) * edge * edge)
        gamma = fluid.viscosity_pg_per_um_us / (b * n_vertices_per_um2 * integral / volume)
    return CouplingParameters(
        fluid_types=fluid_types,
        membrane_types=membrane_types,
        wca_epsilon=fluid.density_pg_per_um3 * fluid.sound_speed_um_per_us**2 * volume,
        wca_sigma_um=sigma,
        wca_cutoff_um=2.0 ** (1.0 / 6.0) * sigma,
        dpd_gamma=gamma,
        dpd_cutoff_um=rc,
        temperature_K=fluid.temperature_K if fluid.kind == "sdpd" else 0.0,
        seed=seed,
        plugin_style=fluid.kind != "sdpd",
        bounceback_group=bounceback_group if method == "bounceback" else "",
        separate_fluids=separate_fluids if method == "bounceback" else "",
        fluid_exclusion_um=BOUNCEBACK_LATTICE_GAP_PER_SPACING * dx if method == "bounceback" else 0.0,
    )
