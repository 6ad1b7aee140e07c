"""Run configuration: static scheme switches, differentiable parameters, solver settings.

Three objects, kept apart on purpose (as optax keeps hyper-parameters apart from state):

* :class:`Schemes` -- which accuracy schemes are on. Hashable and static: a scheme that
  is off is not traced at all.
* :class:`Params` -- the continuous coefficients a user may tune by gradient (PPE
  relaxation, compressibility, viscosity, DS strength and threshold, ECS scale). An
  ``equinox.Module`` whose leaves are arrays.
* :class:`Config` -- everything else (time step, radii, tolerances, output); static.

Every value is validated on construction; an impossible value raises
:class:`ConfigError` naming the field and the reason.
"""

from __future__ import annotations

import dataclasses
import json
import math
from typing import Any

import equinox as eqx
import jax
import jax.numpy as jnp

from .kernels import KERNELS


X64_OFF = ("float64 needs JAX's 64-bit mode, which is off: call jax.config.update('jax_enable_x64', True) "
           "at the start of the program (mpsjax does not switch this process-wide flag for you), "
           "or use Config(dtype='float32')")


class ConfigError(ValueError):
    """A configuration value that cannot work; ``field`` names it."""

    def __init__(self, field: str, reason: str):
        self.field = field
        super().__init__(f"invalid {field}: {reason}")


def _check(condition: bool, field: str, reason: str) -> None:
    if not condition:
        raise ConfigError(field, reason)


# --------------------------------------------------------------------------- schemes

GRADIENTS = ("pmin", "midpoint", "difference", "tic", "variational")
PPE_OPERATORS = ("laplacian", "projection")
DS_FORMS = ("position", "velocity")
METHODS = ("semi-implicit", "weakly-compressible")

SCHEME_FLAGS = {"HS": "hs", "HL": "hl", "ECS": "ecs", "GC": "gc", "DS": "ds"}
KERNEL_NAMES = {"wendland": "WEND", "wendland4": "WEND4", "wendland6": "WEND6"}
"""The name of each Wendland kernel in a preset (``MPS-HS-HL-ECS-GC-DS-WEND6``)."""

PRESETS: dict[str, tuple[str, ...]] = {
    "MPS": (),
    "MPS-HS": ("HS",),
    "MPS-HS-HL": ("HS", "HL"),
    "MPS-HS-HL-ECS": ("HS", "HL", "ECS"),
    "MPS-HS-HL-ECS-GC": ("HS", "HL", "ECS", "GC"),
    "MPS-HS-HL-ECS-GC-DS": ("HS", "HL", "ECS", "GC", "DS"),
    "MPS-HS-HL-ECS-GC-DS-WEND": ("HS", "HL", "ECS", "GC", "DS", "WEND"),
}

DEFAULT_PRESET = "MPS-HS-HL-ECS-GC-DS"
"""The preset of ``Config()`` and of ``mpsjax run`` without ``--schemes``: the seed's
schemes without the Wendland kernel (docs/benchmarks.md gives why it is the default)."""

EC_PRESET: dict[str, Any] = dict(hs=True, ppe="projection", gradient="variational", clamp_negative=False,
                                 kernel="wendland")
"""The energy-conserving preset ``EC`` (``--schemes EC``): the exact projection
(:mod:`mpsjax.schemes.projection`) with its adjoint gradient, the HS source (the
projection's divergence), the Wendland kernel (its ``w'/r`` vanishes at ``re``, so a pair
entering the radius does not change the constraint abruptly: the force-free drop keeps
0.991-0.994 of its kinetic energy against 0.967-0.970 with the standard kernel), no clamp,
no GC/ECS/DS/shifting. Not stable at rest under gravity: ``docs/numerics.md``."""

WC_PRESET: dict[str, Any] = dict(method="weakly-compressible", gradient="variational", clamp_negative=False,
                                 collision=False, kernel="wendland", pressure_diffusion=True)
"""The weakly compressible preset ``WC`` (``--schemes WC``): the explicit step of
:mod:`mpsjax.weakly_compressible` (pressure evolved with the MPS divergence and a
renormalised diffusion, :mod:`mpsjax.schemes.wc`; the pair force the adjoint of that
divergence; Adami walls; kick-drift-kick at the acoustic step), the Wendland kernel."""


@dataclasses.dataclass(frozen=True)
class Schemes:
    """Static switches of the accuracy schemes (docs/numerics.md section 5).

    Attributes:
        hs: higher-order source term, exact ``Dn/Dt`` (Khayyer & Gotoh 2009).
        hl: higher-order Laplacian in the PPE (Khayyer & Gotoh 2010).
        hl_form: ``"normalised"`` (the HL pair coefficient scaled so the operator is
            exact for quadratics on the lattice) or ``"published"`` (the paper's
            ``(1/n0) sum p_ij (w'' - w'/r)``, which over-predicts the Laplacian of
            ``x^2`` by 2.13 (standard kernel, 3.1 l0: 1.86) on a lattice).
        ecs: error-compensating source with dynamic coefficients (Khayyer & Gotoh 2011).
        gc: gradient correction matrix (Khayyer & Gotoh 2011).
        ds: dynamic stabilisation (Tsuruta, Khayyer & Gotoh 2013).
        kernel: ``"standard"`` (``re/r - 1``), ``"wendland"`` (C2, the seed's eq. 2),
            ``"wendland4"`` or ``"wendland6"`` (C4, C6: :mod:`mpsjax.kernels`); the preset
            names them ``WEND``, ``WEND4``, ``WEND6``.
        gradient: ``"pmin"`` (Koshizuka et al. 1998), ``"midpoint"`` (antisymmetric pair
            numerator ``p_i + p_j``, Oochi 2010, which conserves linear momentum; called
            ``"cmps"`` before 2026-12-20, a name old run files still carry; the
            ``p_hat``-subtracted numerator of Khayyer & Gotoh 2008's CMPS as restated
            in docs/numerics.md section 5 gives no force for a linear field and is not offered) or
            ``"difference"`` (``p_j - p_i``: exact for linear fields, no repulsion at all;
            meant for use with ``shifting``, which then keeps the particles ordered) or
            ``"tic"`` (tensile instability control, Sun et al. 2018, CMAME 345: the
            midpoint numerator ``p_i + p_j`` where ``p_i >= 0`` or ``i`` is on the free
            surface, ``p_j - p_i`` for an interior particle in tension, whose pair forces
            then cannot turn attractive and clump it; for ``clamp_negative=False``) or
            ``"variational"`` (``-(1/(kappa n0)) sum_j (w'/r)(p_i + p_j) r_ij`` over
            ``re_pnd``: the adjoint of the HS divergence, Hamiltonian MPS's pair force).
        mixed_source: with ``hs``, add the PND-error term of the standard source,
            ``-gamma_m (rho/dt^2)(n* - n0)/n0`` with ``gamma_m`` =
            ``params.mixed_relaxation`` (a mixed source in the spirit of Tanaka &
            Masunaga 2010): the velocity-based HS source alone never corrects an
            accumulated expansion or compression.
        shifting: Fickian particle shifting after the step (Lind et al. 2012, Skillen
            et al. 2013), tangential near the free surface, with the Taylor correction
            of the velocity (:func:`mpsjax.schemes.shifting.shift`).
        ppe: ``"laplacian"`` (the PPE ``L p = S`` with the standard or HL Laplacian) or
            ``"projection"`` (the exact projection ``D G p = (rho/dt) D u*`` of
            :mod:`mpsjax.schemes.projection`: requires ``hs`` and the
            ``"variational"`` gradient, its adjoint; excludes ``gc``).
        ds_form: ``"position"`` (default: the DS displacement moves the positions, and
            the close pairs' approach velocity is removed, a change bounded by that speed:
            dt-consistent) or ``"velocity"`` (the OpenMps form: also a velocity kick
            ``gap/(n0 dt)``, which grows as dt shrinks; kept to reproduce earlier runs).
            :mod:`mpsjax.schemes.stabilisation`.
        collision: Koshizuka-type inelastic collision model for too-close pairs (on by
            default: without it, isolated splash particles carry p = 0 and pass through
            wall particles; measured in the default dam break).
        clamp_negative: set negative pressures to zero after the solve.
        method: ``"semi-implicit"`` (a pressure solve every step: every preset but ``WC``)
            or ``"weakly-compressible"`` (the explicit step of ``WC``,
            :mod:`mpsjax.weakly_compressible`: no solve; requires the ``"variational"``
            gradient and excludes HS/HL/ECS/GC/DS, shifting, collision and the clamp).
        pressure_diffusion: with ``"weakly-compressible"``, the renormalised pressure
            diffusion of :mod:`mpsjax.schemes.wc` (strength ``params.pressure_diffusion``).
    """

    hs: bool = False
    hl: bool = False
    hl_form: str = "normalised"
    ecs: bool = False
    gc: bool = False
    ds: bool = False
    kernel: str = "standard"
    gradient: str = "pmin"
    mixed_source: bool = False
    shifting: bool = False
    collision: bool = True
    clamp_negative: bool = True
    ppe: str = "laplacian"
    ds_form: str = "position"
    method: str = "semi-implicit"
    pressure_diffusion: bool = False

    def __post_init__(self):
        _check(self.kernel in KERNELS, "schemes.kernel", f"must be one of {KERNELS}")
        _check(self.hl_form in ("normalised", "published"), "schemes.hl_form",
               "must be 'normalised' or 'published'")
        _check(self.gradient in GRADIENTS, "schemes.gradient", f"must be one of {GRADIENTS}")
        _check(self.ppe in PPE_OPERATORS, "schemes.ppe", f"must be one of {PPE_OPERATORS}")
        _check(self.ds_form in DS_FORMS, "schemes.ds_form", f"must be one of {DS_FORMS}")
        if self.ppe == "projection":
            _check(self.hs, "schemes.hs", "the projection PPE needs the HS source (its divergence is the HS rate)")
            _check(self.gradient == "variational", "schemes.gradient",
                   "the projection PPE needs the 'variational' gradient (the adjoint of its divergence)")
            _check(not self.gc, "schemes.gc", "GC breaks D = -G^T, which the projection PPE relies on")
        _check(self.method in METHODS, "schemes.method", f"must be one of {METHODS}")
        if self.method == "weakly-compressible":
            _check(self.gradient == "variational", "schemes.gradient",
                   "the weakly compressible step needs the 'variational' gradient (the adjoint of its divergence)")
            on = [name for name in ("hs", "hl", "ecs", "gc", "ds", "mixed_source", "shifting", "collision",
                                    "clamp_negative") if getattr(self, name)]
            _check(not on, "schemes", f"the weakly compressible step has no pressure solve or "
                                      f"semi-implicit scheme to apply: switch off {on}")
            _check(self.ppe == "laplacian", "schemes.ppe", "the weakly compressible step solves no PPE")
        else:
            _check(not self.pressure_diffusion, "schemes.pressure_diffusion",
                   "is the weakly compressible step's (method='weakly-compressible')")

    @property
    def preset(self) -> str:
        """The preset this combination starts from: the seed's name of its HS/HL/ECS/GC/DS
        and kernel switches (``MPS-HS-HL-ECS-GC-DS-WEND``), or ``EC`` for the projection."""
        if self.ppe == "projection":
            return "EC"
        if self.method == "weakly-compressible":
            return "WC"
        parts = ["MPS"] + [name for name, flag in SCHEME_FLAGS.items() if getattr(self, flag)]
        if self.kernel != "standard":
            parts.append(KERNEL_NAMES[self.kernel])
        return "-".join(parts)

    @property
    def label(self) -> str:
        """Every switch: :attr:`preset`, then each switch that differs from that preset's
        defaults (``gradient=midpoint``, ``shifting``, ``no-clamp_negative`` ...).

        >>> Schemes.parse("MPS-HS-HL", gradient="midpoint", clamp_negative=False).label
        'MPS-HS-HL [gradient=midpoint, no-clamp_negative]'
        """
        base = self.preset
        if base in ("EC", "WC"):
            reference = Schemes(**(EC_PRESET if base == "EC" else WC_PRESET))
        else:  # the preset's scheme switches, every other switch at its default
            reference = Schemes(kernel=self.kernel, **{flag: getattr(self, flag) for flag in SCHEME_FLAGS.values()})
        changed = []
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if value == getattr(reference, f.name):
                continue
            if isinstance(value, bool):
                changed.append(f.name if value else f"no-{f.name}")
            else:
                changed.append(f"{f.name}={value}")
        return base + (f" [{', '.join(changed)}]" if changed else "")

    @classmethod
    def parse(cls, text: str, **overrides: Any) -> "Schemes":
        """Parse ``--schemes``: a preset name, a comma list, ``all`` or ``none``.

        >>> Schemes.parse("HS,HL").preset
        'MPS-HS-HL'
        """
        text = text.strip()
        if text.upper() in ("EC", "WC"):
            return cls(**{**(EC_PRESET if text.upper() == "EC" else WC_PRESET), **overrides})
        if text.upper() in ("NONE", "MPS", ""):
            names: tuple[str, ...] = ()
        elif text.upper() == "ALL":
            names = PRESETS["MPS-HS-HL-ECS-GC-DS-WEND"]
        elif text.upper() in PRESETS:
            names = PRESETS[text.upper()]
        else:
            names = tuple(part.strip().upper() for part in text.split(",") if part.strip())
        known = set(SCHEME_FLAGS) | set(KERNEL_NAMES.values())
        unknown = [n for n in names if n not in known]
        _check(not unknown, "schemes",
               f"unknown scheme(s) {unknown}; use a preset {list(PRESETS)}, 'all', 'none' "
               f"or a comma list of {sorted(known)}")
        kwargs: dict[str, Any] = {flag: name in names for name, flag in SCHEME_FLAGS.items()}
        kernel = [k for k, name in KERNEL_NAMES.items() if name in names]
        _check(len(kernel) <= 1, "schemes", f"names more than one kernel: {[KERNEL_NAMES[k] for k in kernel]}")
        kwargs["kernel"] = kernel[0] if kernel else "standard"
        kwargs.update(overrides)
        return cls(**kwargs)


# --------------------------------------------------------------------------- params


class Params(eqx.Module):
    """Differentiable coefficients (array leaves; ``jax.grad`` may flow into each).

    Attributes:
        relaxation: PPE relaxation ``gamma`` of the PND source (MPS-Basic uses 0.2).
        compressibility: ``alpha`` in 1/Pa; adds ``-(rho alpha/dt^2) p`` to the PPE and
            makes it strictly positive definite (MPS-Basic: 0.45e-9).
        viscosity: kinematic viscosity ``nu`` (m^2/s).
        ds_strength: DS restoring fraction per step (OpenMps: 1/2 of the overlap,
            divided by n0).
        ds_threshold: DS distance ``d_DS`` in units of ``l0``.
        ecs_scale: multiplies the ECS term (1 = Khayyer & Gotoh's dynamic coefficients).
        mixed_relaxation: ``gamma_m`` of the PND-error term of the mixed source.
        projection_stabilisation: ``epsilon`` of the projection PPE
            ``((1 - epsilon) D G + epsilon L) p = b`` (``Schemes.ppe = "projection"``;
            :mod:`mpsjax.schemes.projection`): lifts the odd-even pressure modes that
            ``D G`` cannot see, and leaves ``D u ~ epsilon (L - D G) p``, which is small
            for a smooth pressure; for ``epsilon <= 1/2`` the step still only removes
            kinetic energy.
        shifting_coefficient: ``A`` of the shifting diffusivity ``D = A l0 |u_i| dt``
            (Skillen et al. 2013 use 1-6 with the smoothing length for ``l0``).
        pressure_diffusion: ``delta`` of the weakly compressible step's pressure diffusion
            ``nu_p = delta l0 c0`` (:mod:`mpsjax.schemes.wc`; delta-SPH's 0.1).

    Discrete decisions (free-surface thresholds, collision distance, the negative
    pressure clamp, p_min) are not parameters here: they carry no useful gradient.
    """

    relaxation: Any = 0.2
    compressibility: Any = 0.45e-9
    viscosity: Any = 1.0e-6
    ds_strength: Any = 0.5
    ds_threshold: Any = 0.9
    ecs_scale: Any = 1.0
    mixed_relaxation: Any = 0.02
    shifting_coefficient: Any = 2.0
    projection_stabilisation: Any = 0.05
    pressure_diffusion: Any = 0.1

    def __check_init__(self):
        for name in ("relaxation", "compressibility", "viscosity", "ds_strength", "ds_threshold",
                     "mixed_relaxation", "shifting_coefficient", "projection_stabilisation", "pressure_diffusion"):
            value = getattr(self, name)
            if isinstance(value, (int, float)):
                _check(value >= 0, f"params.{name}", f"must be >= 0, got {value}")
        if isinstance(self.ds_threshold, (int, float)):
            _check(0 < self.ds_threshold < 1.5, "params.ds_threshold",
                   f"is a ratio of l0 in (0, 1.5), got {self.ds_threshold}")

    def astype(self, dtype) -> "Params":
        """The same parameters as scalar arrays of ``dtype``."""
        return jax.tree_util.tree_map(lambda v: jnp.asarray(v, dtype), self)

    def to_dict(self) -> dict[str, float]:
        return {f.name: float(getattr(self, f.name)) for f in dataclasses.fields(self)}


PARAM_NAMES = tuple(f.name for f in dataclasses.fields(Params))


# --------------------------------------------------------------------------- config


MULTIGRID_MIN_PARTICLES = 2000
"""Particle count from which ``cg_preconditioner="auto"`` picks the multigrid V-cycle.

Measured (2-core CPU, MPS-HS-HL-ECS-GC-DS, float64, cg_tol 1e-8, ms per step Jacobi /
multigrid): hydrostatic tank 760 particles 11.1 / 12.2, standing wave 1,216 particles
18.4 / 34.7, dam break 2,464 particles 32 / 16 on 2026-12-15 and 41 / 51 on 2026-12-16,
9,198 particles 195 / 81 and 278 / 240. Below 2k Jacobi was faster on both days.
"""


@dataclasses.dataclass(frozen=True)
class Config:
    """Static solver settings. Radii and distances are ratios of the spacing ``l0``.

    Attributes:
        schemes: the scheme switches (default: the preset :data:`DEFAULT_PRESET`, as on
            the command line).
        dt: maximum (and, if ``adaptive_dt`` is off, fixed) time step (s); ``None``
            (default): the scene's step, ``scene.defaults["dt"]``, as on the command line
            (:meth:`for_scene`).
        courant: target Courant number ``max|u| dt / l0`` of the adaptive step.
        courant_max: a step whose Courant number (with the velocity after the step)
            exceeds this stops the run with a CFL error.
        adaptive_dt: shrink dt to keep the Courant number at ``courant``.
        dt_min: the adaptive step may not fall below this (s); the run stops with a
            CFL error instead of crawling (default ``dt / 200``).
        re_pnd: radius of the PND, the source terms and free-surface test (2.1).
        re_grad: radius of the pressure gradient, GC and DS normalisation (2.1).
        re_lap: radius of the Laplacian, the neighbour count and viscosity (3.1).
        surface_beta: free surface if ``n < beta n0`` ...
        surface_count_beta: ... and the neighbour count ``N < beta_N N0`` (polymps).
        cg_tol: relative residual ``||b - A p|| / ||b||`` at which CG stops.
        cg_maxiter: CG iterations before the step is reported as non-converged.
        cg_preconditioner: ``"auto"`` (default: ``"jacobi"`` below
            :data:`MULTIGRID_MIN_PARTICLES` particles, ``"multigrid"`` from there on),
            ``"multigrid"`` (a V-cycle of :mod:`mpsjax.multigrid`), ``"jacobi"``
            (diagonal) or ``"none"`` (plain CG; for measurement).
        cg_warm_start: start CG from the previous step's pressure (default) or from zero.
        collision_distance: the collision model acts on approaching pairs closer than
            this (ratio of l0).
        restitution: coefficient of restitution of the collision model.
        gc_min_det: GC falls back to the plain gradient where ``det(B) d^2`` is below
            this (``B`` the moment matrix, ``det(B) d^2 = 1`` on a full lattice), and on
            free-surface particles.
        skin: neighbour-list skin (ratio of l0): the list is rebuilt only when a
            particle moved more than half of it.
        capacity_multiplier: neighbour capacity over the initial count. 1.25 gives 45
            slots with the default radii: the 36 lattice neighbours within re_lap + skin =
            3.6 l0, the 8 at sqrt(13) l0 = 3.606 l0 that enter under 0.16 % compression,
            and one more; the next shell (4 l0) needs 10 %. Every pair operator and CG
            product sweeps all slots, so fewer are faster: 1.25 against 1.5 (54 slots) made
            the 6,930-particle dam break 15-20 % faster (EPYC, 2026-12-17), with no
            overflow through the impact. An overflow reallocates (at least 1.15x the slots).
        dtype: ``"float64"`` or ``"float32"`` for the particle arrays.
        t_end: end time (s).
        output_every: interval of frames and of the HDF5 flushes (s).
        shifting_max: largest shift of one step (ratio of l0); larger shifts are scaled
            down to it.
        budget: account, every step, for the mechanical energy each mechanism adds or
            removes (:meth:`mpsjax.step.Model.budget_names`; HDF5 group ``budget/``).
        sound_speed_factor: the weakly compressible step's ``c0`` over
            ``max(sqrt(g H), U)`` (:func:`mpsjax.schemes.wc.sound_speed`; >= 10 keeps
            the density within ~1 %).
        acoustic_courant: the weakly compressible step's ``C`` of ``dt <= C l0 / (c0 +
            max|u|)``.
        wc_walls: the weakly compressible step's walls and dummies: ``"adami"`` (their
            pressure extrapolated from the fluid, Adami et al. 2012) or ``"dynamic"``
            (their pressure evolved by the fluid's equation, as DualSPHysics's dynamic
            boundary: the walls then store elastic energy and the exchange is conservative).
        re_wc: the radius of every operator of the weakly compressible step (its
            divergence, pair force, walls' pressure, diffusion and viscosity; ratio of l0).
            4.0, the support of delta-SPH's Wendland kernel at h = 2 dx (Antuono et al.
            2010): on the standing wave (dx 0.02 m, 5 s, 2026-12-25) the pressure diffusion
            removed 4.18 / 2.05 / 0.91 J/m (of 5.02) at 2.1 / 3.1 / 4.0 l0, at 7x the cost
            per particle-step from 2.1 to 4.0 l0 (benchmarks/results/wc_variants.json).
    """

    schemes: Schemes = dataclasses.field(default_factory=lambda: Schemes.parse(DEFAULT_PRESET))
    dt: float | None = None
    courant: float = 0.2
    courant_max: float = 0.5
    adaptive_dt: bool = True
    dt_min: float | None = None
    re_pnd: float = 2.1
    re_grad: float = 2.1
    re_lap: float = 3.1
    surface_beta: float = 0.97
    surface_count_beta: float = 0.85
    cg_tol: float = 1e-8
    cg_maxiter: int = 1000
    cg_preconditioner: str = "auto"
    cg_warm_start: bool = True
    collision_distance: float = 0.5
    restitution: float = 0.2
    gc_min_det: float = 0.3
    skin: float = 0.5
    capacity_multiplier: float = 1.25
    dtype: str = "float64"
    t_end: float = 1.0
    output_every: float = 0.05
    shifting_max: float = 0.1
    budget: bool = False
    sound_speed_factor: float = 10.0
    acoustic_courant: float = 0.2
    re_wc: float = 4.0
    wc_walls: str = "adami"

    def __post_init__(self):
        _check(self.dt is None or (math.isfinite(self.dt) and self.dt > 0), "dt", f"must be > 0, got {self.dt}")
        _check(0 < self.courant <= self.courant_max, "courant",
               f"must be in (0, courant_max={self.courant_max}], got {self.courant}")
        _check(self.courant_max <= 1.0, "courant_max",
               f"a particle may not cross more than one spacing per step, got {self.courant_max}")
        if self.dt_min is not None:
            _check(0 < self.dt_min <= (self.dt if self.dt is not None else math.inf), "dt_min", f"must be in (0, dt], got {self.dt_min}")
        _check(self.re_pnd >= 1.5, "re_pnd",
               f"re must exceed the spacing l0 with room for neighbours (>= 1.5 l0), got {self.re_pnd}")
        _check(self.re_grad >= 1.5, "re_grad",
               f"re must exceed the spacing l0 with room for neighbours (>= 1.5 l0), got {self.re_grad}")
        _check(self.re_lap >= 1.5, "re_lap",
               f"re must exceed the spacing l0 with room for neighbours (>= 1.5 l0), got {self.re_lap}")
        _check(0 < self.surface_beta < 1, "surface_beta", f"must be in (0, 1), got {self.surface_beta}")
        _check(0 < self.surface_count_beta <= 1, "surface_count_beta",
               f"must be in (0, 1], got {self.surface_count_beta}")
        _check(0 < self.cg_tol < 1, "cg_tol", f"must be in (0, 1), got {self.cg_tol}")
        _check(self.cg_maxiter >= 1, "cg_maxiter", f"must be >= 1, got {self.cg_maxiter}")
        _check(self.cg_preconditioner in ("auto", "jacobi", "multigrid", "none"), "cg_preconditioner",
               f"must be 'auto', 'jacobi', 'multigrid' or 'none', got {self.cg_preconditioner!r}")
        _check(0 < self.collision_distance < 1, "collision_distance",
               f"must be in (0, 1) l0, got {self.collision_distance}")
        _check(0 <= self.restitution <= 1, "restitution", f"must be in [0, 1], got {self.restitution}")
        _check(self.skin >= 0, "skin", f"must be >= 0, got {self.skin}")
        _check(self.capacity_multiplier >= 1.0, "capacity_multiplier",
               f"must be >= 1, got {self.capacity_multiplier}")
        _check(self.dtype in ("float32", "float64"), "dtype", f"must be float32 or float64, got {self.dtype}")
        _check(self.t_end > 0, "t_end", f"must be > 0, got {self.t_end}")
        _check(0 < self.shifting_max <= 0.5, "shifting_max", f"must be in (0, 0.5] l0, got {self.shifting_max}")
        _check(self.output_every > 0, "output_every", f"must be > 0, got {self.output_every}")
        _check(self.sound_speed_factor >= 1, "sound_speed_factor",
               f"c0 below the flow's speed makes it supersonic, got {self.sound_speed_factor}")
        _check(self.wc_walls in ("adami", "dynamic"), "wc_walls", f"must be 'adami' or 'dynamic', got {self.wc_walls!r}")
        _check(self.re_wc >= 1.5, "re_wc", f"re must exceed the spacing l0 with room for neighbours (>= 1.5 l0), got {self.re_wc}")
        _check(0 < self.acoustic_courant <= 1, "acoustic_courant", f"must be in (0, 1], got {self.acoustic_courant}")
        if self.dtype == "float32":
            _check(self.cg_tol >= 1e-6, "cg_tol",
                   f"float32 cannot reach a relative residual of {self.cg_tol}; use >= 1e-6 or float64")

    @property
    def minimum_dt(self) -> float:
        return self.dt_min if self.dt_min is not None else self.dt / 200.0

    def replace(self, **changes: Any) -> "Config":
        return dataclasses.replace(self, **changes)

    def for_scene(self, scene) -> "Config":
        """This configuration for ``scene``: ``dt=None`` becomes the scene's step
        (``scene.defaults["dt"]``, the step ``mpsjax run`` takes) and ``cg_preconditioner``
        "auto" is resolved for its particle count (:meth:`for_particles`)."""
        config = self
        if config.schemes.method == "weakly-compressible":
            return config._for_weakly_compressible(scene).for_particles(scene.n)
        if config.dt is None:
            if "dt" not in scene.defaults:
                raise ConfigError("dt", f"the scene '{scene.name}' recommends no time step "
                                        "(scene.defaults has no 'dt'); give Config(dt=...)")
            config = config.replace(dt=float(scene.defaults["dt"]))
        return config.for_particles(scene.n)

    def _for_weakly_compressible(self, scene) -> "Config":
        """The explicit step's ``dt``: its stable limit
        (:func:`mpsjax.schemes.wc.time_step_limit` at ``c0``) where unset; refused above it."""
        from .schemes import wc

        c0 = wc.sound_speed(scene, self.sound_speed_factor)
        viscosity = float(scene.defaults.get("viscosity", Params().viscosity))
        limit = wc.time_step_limit(scene.l0, c0, viscosity, scene.g, self.acoustic_courant)
        if self.dt is None:
            return self.replace(dt=limit)
        _check(self.dt <= limit * (1 + 1e-9), "dt",
               f"{self.dt:g} s is above the weakly compressible step's limit {limit:.4g} s (acoustic CFL "
               f"{self.acoustic_courant} l0 / c0 with c0 = {c0:.4g} m/s at dx = {scene.l0:g} m); leave dt unset "
               "for the limit")
        return self

    def for_particles(self, n: int) -> "Config":
        """This configuration with ``cg_preconditioner="auto"`` resolved for ``n`` particles."""
        if self.cg_preconditioner != "auto":
            return self
        return self.replace(cg_preconditioner="multigrid" if n >= MULTIGRID_MIN_PARTICLES else "jacobi")

    def to_dict(self) -> dict[str, Any]:
        out = dataclasses.asdict(self)
        out["schemes"]["label"] = self.schemes.label
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "Config":
        data = dict(data)
        schemes = dict(data.pop("schemes", {}))
        schemes.pop("label", None)
        if schemes.get("gradient") == "cmps":  # the midpoint gradient's name before 2026-12-20
            schemes["gradient"] = "midpoint"
        return cls(schemes=Schemes(**schemes), **data)

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), sort_keys=True)
