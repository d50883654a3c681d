"""The run-file schema: every key, its default and its meaning.

A run is one TOML file: flat keys at the top level and one ``[[body]]`` table
per star. Defaults live here; a run file only overrides them. Unknown keys,
wrong types, NaN or inf and out-of-range values are refused with a
:class:`ConfigError` that names the key, the value and what is allowed.
"""

import copy
import difflib
import json
import math
import re
import tomllib
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, PrivateAttr, ValidationError, field_validator, model_validator

from .integrators import INTEGRATORS
from .kernels import KERNELS


class ConfigError(ValueError):
    """A run file that cannot be run; the message says which key and why."""


_STRICT = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False)

Positive = Annotated[float, Field(gt=0)]
NonNegative = Annotated[float, Field(ge=0)]
# masses and lengths: within 100 orders of magnitude of 1, so that their
# squares and the densities they make stay finite in double precision
Scale = Annotated[float, Field(ge=1e-100, le=1e100)]


class Body(BaseModel):
    """One body: ``n_particles`` points in a ball (a star) or a box, random or on a lattice."""

    model_config = _STRICT

    n_particles: Annotated[int, Field(gt=0)] = Field(
        description=("particles of the body, > 0"),
    )
    shape: Literal["ball", "box"] = Field(
        "ball",
        description=('"ball" (radius around center) or "box" (lower to upper corner; touching boxes do not overlap)'),
    )
    lower: list[float] | None = Field(
        None,
        description=("lower corner of a box body, `dim` numbers"),
    )
    upper: list[float] | None = Field(
        None,
        description=("upper corner of a box body, `dim` numbers, each above lower's"),
    )
    lattice: Literal["random", "cubic", "hexagonal"] = Field(
        "random",
        description=(
            '"random" (uniform random points), "cubic" or "hexagonal" (a lattice filling the shape: a box '
            "must hold a full lattice; a ball gets the n points nearest its centre; hexagonal is triangular "
            "in 2D and close packed in 3D, evenly spaced in 1D)"
        ),
    )
    mass: Scale = Field(
        2.0,
        description=("total mass of the body, in [1e-100, 1e100]; each particle has mass / n_particles"),
    )
    radius: Scale = Field(
        0.75,
        description=(
            "radius of the initial ball (disc in 2D, segment in 1D) of uniform random points, in [1e-100, 1e100]"
        ),
    )
    center: list[float] | None = Field(
        None,
        description=("centre, `dim` numbers"),
    )
    velocity: list[float] | None = Field(
        None,
        description=("bulk velocity, `dim` numbers"),
    )
    internal_energy: NonNegative | None = Field(
        None,
        description=(
            'u of the body\'s particles (`eos = "adiabatic"` only, >= 0); default u = k rho^(gamma-1) / (gamma '
            "- 1) from the initial SPH density, so the body starts on the adiabat P = k rho^gamma"
        ),
    )


#: the most rows of diagnostics.csv a fixed-dt run may ask for (steps /
#: diagnostics_every): some 2.5 GB of text
MAX_DIAGNOSTIC_ROWS = 10_000_000


class RunConfig(BaseModel):
    """Every key of a run file. Comments give the meaning of each."""

    model_config = _STRICT

    dim: Literal[1, 2, 3] = Field(
        2,
        description=("number of space dimensions: 1, 2 or 3"),
    )
    kernel: str = Field(
        "cubic",
        description=(
            '"cubic" (M4 spline, eq. 5, support 2h), "gaussian" (eq. 4), "quintic" (M6 spline, support 3h), '
            '"wendland_c2", "wendland_c4", "wendland_c6" (Dehnen & Aly 2012, support 2h)'
        ),
    )
    smoothing_length: Any = Field(
        "report",
        description=(
            'h: a number, "report" for eq. (16), h = dt / sqrt(N/1000), or "adaptive": every particle\'s h_i = '
            "eta (m_i / rho_i)^(1/d), solved with the density (Newton-Raphson with bisection, to 1e-4 h) with "
            'the grad-h terms in the forces (Springel & Hernquist 2002; Price 2012), or "file": the h of '
            "initial_conditions, fixed per particle; a number must lie between 0.05 and 1000 mean particle "
            "spacings of every body"
        ),
    )
    eta: Annotated[float, Field(ge=0.5, le=5)] | None = Field(
        None,
        description=(
            'h / (m / rho)^(1/d) with `smoothing_length = "adaptive"`, in [0.5, 5]; default 1.2 (cubic, '
            "Gaussian), 1.0 (quintic), 1.4, 1.45, 1.6 (Wendland C2, C4, C6)"
        ),
    )
    h_max: Positive | None = Field(
        None,
        description=(
            "cap of an adaptive h (a particle that leaves the gas keeps it; default 10 times the largest starting h;"
            " at least the smallest)"
        ),
    )
    dt: Any = Field(
        0.04,
        description=(
            'fixed time step, or "courant": each step the smallest of `courant` h / v_sig (signal velocity, '
            "Monaghan 1997), 0.25 sqrt(h / |a|), 0.5 / sqrt(g) and 1 / eps"
        ),
    )
    steps: Annotated[int, Field(gt=0)] = Field(
        200,
        description=("number of steps (fixed dt only)"),
    )
    output_every: Annotated[int, Field(gt=0)] = Field(
        10,
        description=(
            "steps between snapshots (at most `steps`; when not given, 10 or `steps` if fewer; at most 100000 "
            "snapshots in all); the last step is always written"
        ),
    )
    diagnostics_every: Annotated[int, Field(gt=0)] | None = Field(
        None,
        description=(
            "steps between rows of diagnostics.csv (energies, momenta, dt) and of bodies.csv (each body's centre of "
            "mass, bulk velocity, energies; two or more bodies), besides the rows of every snapshot; "
            f"when not given, one row per snapshot (at most {MAX_DIAGNOSTIC_ROWS} rows with a fixed dt). Each row "
            "is a pass over the particles, cheaper than a step"
        ),
    )
    courant: Annotated[float, Field(gt=0, le=1)] = Field(
        0.3,
        description=('Courant number of `dt = "courant"`, in (0, 1]'),
    )
    t_end: Positive | None = Field(
        None,
        description=("end time of a time-bounded run; the last step is shortened to land on it"),
    )
    output_interval: Positive | None = Field(
        None,
        description=(
            "time between snapshots (at most 100000 to `t_end`); steps are shortened so outputs land exactly on "
            "its multiples"
        ),
    )
    seed: Annotated[int, Field(ge=0)] = Field(
        42,
        description=("seed of the random initial positions"),
    )
    k: Scale = Field(
        0.1,
        description=("polytropic constant in P = k rho^(1+1/n), in [1e-100, 1e100]"),
    )
    n: Annotated[float, Field(ge=0.1, le=100)] = Field(
        1.0,
        description=("polytropic index, in [0.1, 100]"),
    )
    damping: NonNegative = Field(
        1.0,
        description=("eps of eq. (17), >= 0"),
    )
    eos: Literal["polytropic", "adiabatic"] = Field(
        "polytropic",
        description=(
            '"polytropic" (P = k rho^(1+1/n), eq. 2) or "adiabatic" (P = (gamma - 1) rho u with u evolved by '
            "the SPH energy equation, viscous heating included)"
        ),
    )
    gamma: Annotated[float, Field(gt=1, le=10)] | None = Field(
        None,
        description=('adiabatic index of the ideal gas (`eos = "adiabatic"` only), in (1, 10]'),
    )
    viscosity: Literal["none", "monaghan"] = Field(
        "none",
        description=('"none" or "monaghan": artificial viscosity in Monaghan\'s (1997) signal-velocity form'),
    )
    alpha: Annotated[float, Field(ge=0, le=10)] = Field(
        1.0,
        description=("linear viscosity coefficient, in [0, 10]"),
    )
    beta: Annotated[float, Field(ge=0, le=20)] | None = Field(
        None,
        description=("quadratic viscosity coefficient, in [0, 20]"),
    )
    viscosity_switch: Literal["none", "morris_monaghan", "cullen_dehnen"] = Field(
        "none",
        description=(
            '"none", "morris_monaghan" (Morris & Monaghan 1997) or "cullen_dehnen" (Cullen & Dehnen 2010): '
            "alpha per particle"
        ),
    )
    alpha_min: Annotated[float, Field(ge=0, le=10)] | None = Field(
        None,
        description=("floor of a switch's alpha (0.1 Morris & Monaghan, 0 Cullen & Dehnen)"),
    )
    alpha_max: Annotated[float, Field(ge=0, le=10)] | None = Field(
        None,
        description=("ceiling of a switch's alpha, and its start"),
    )
    balsara: bool = Field(
        False,
        description=("multiply the viscosity by the Balsara (1995) limiter"),
    )
    conductivity: bool = Field(
        False,
        description=('artificial conductivity of u (Price 2008); needs eos = "adiabatic"'),
    )
    gravity: Any = Field(
        "equilibrium",
        description=(
            'g of eq. (17) (>= 0), or "equilibrium": eq. (22) in `dim` dimensions with the total mass and the '
            "first body's radius"
        ),
    )
    neighbours: Literal["cells", "all_pairs"] = Field(
        "cells",
        description=(
            '"cells" (cell list, O(N); the Gaussian is cut at `gaussian_cutoff` h) or "all_pairs" (every '
            "pair; the exact Gaussian, for small N)"
        ),
    )
    gaussian_cutoff: Annotated[float, Field(ge=2.0, le=8.0)] = Field(
        3.0,
        description=(
            'radius, in units of h, where the Gaussian is cut with `neighbours = "cells"`, in [2, 8]: a cut '
            "at 2 h already drops 0.5%, 1.8% and 4.6% of the kernel's unit weight in 1D, 2D and 3D (at 3 h: "
            "2.2e-5, 1.2e-4, 4.4e-4), and past 8 h the shape is zero (docs/equations.md)"
        ),
    )
    pair_cache: Annotated[int, Field(ge=0, le=4096)] = Field(
        384,
        description=(
            "bytes a particle that the pair cache may take, in [0, 4096]: in 1D and 2D, where the loops find "
            "each particle's partners (the standard scheme, an adaptive h, the cut Gaussian), the density loop "
            "keeps each pair's 1 / r and kernel gradients for the force loop (16 bytes a pair with one h, 24 with "
            "an adaptive h), and skips it where it would take more; 0 = none (less memory, a slower force loop; "
            "results equal to round-off)"
        ),
    )
    integrator: str = Field(
        "leapfrog",
        description=("time integrator (kick-drift-kick leapfrog, second order)"),
    )
    threads: Annotated[int, Field(ge=0)] = Field(
        0,
        description=(
            "threads of the compiled loops, 0 = automatic (all cores, but one per 1000 particles at most); a count"
            " above the cores numba has runs on those, and the run says so; results are identical at any count"
        ),
    )
    allow_overlap: bool = Field(
        False,
        description=("allow bodies whose initial balls overlap"),
    )
    description: str = Field(
        "",
        description=("free text stored with the outputs"),
    )
    body: Annotated[list[Body], Field(min_length=1)] | None = Field(
        None,
        description=("one `[[body]]` table per star, at least one (unless `initial_conditions`)"),
    )
    initial_conditions: str | None = Field(
        None,
        description=(
            "an HDF5 file of particles replacing the bodies: a toystar snapshot or your own file "
            "(`/PartType0` `Coordinates` (N, 3), `Velocities`, `Masses`; optional `ParticleIDs`, "
            "`InternalEnergies`, `SmoothingLengths` or `ScaleLengths`, `BodyIDs`, `/Header` `Dimension`); a "
            'relative path is relative to the run file; `gravity = "equilibrium"` then uses the file\'s total '
            "mass and its farthest particle from the centre of mass"
        ),
    )

    _ic: Any = PrivateAttr(default=None)  # the particles of initial_conditions, once read
    _source: Any = PrivateAttr(default=None)  # the data as given (before defaults), for model_copy
    _base: Any = PrivateAttr(default=None)  # the folder a relative initial_conditions is relative to

    @model_validator(mode="wrap")
    @classmethod
    def _keep_source(cls, data, handler, info):
        model = handler(data)
        if isinstance(data, dict):
            model._source = copy.deepcopy(data)
            model._base = (info.context or {}).get("base")
        return model

    def model_copy(self, *, update=None, deep=False):
        """A copy with ``update`` applied, validated like a run file (pydantic's
        own model_copy skips validation). Keys of ``update`` are run-file keys,
        or ``body[i].key`` for one body's key. The update applies to the
        configuration as given, so derived defaults (gamma from n, ...) follow."""
        if not update:
            return super().model_copy(deep=deep)
        data = copy.deepcopy(self._source) if self._source is not None else self.to_dict()
        for key, value in update.items():
            set_key(data, key, value)
        return parse_config(data, "model_copy(update=...)", base=self._base)

    @field_validator("kernel", "integrator")
    @classmethod
    def _registered(cls, v, info):
        registry = {"kernel": KERNELS, "integrator": INTEGRATORS}[info.field_name]
        if v not in registry:
            raise ValueError(f"must be one of {sorted(registry)}")
        return v

    @field_validator("smoothing_length")
    @classmethod
    def _smoothing_length(cls, v):
        if v in ("report", "adaptive", "file"):
            return v
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
            raise ValueError('must be a finite number > 0, "report", "adaptive" or "file"')
        return float(v)

    @field_validator("dt")
    @classmethod
    def _dt(cls, v):
        if v == "courant":
            return v
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
            raise ValueError('must be a finite number > 0 or "courant"')
        return float(v)

    @field_validator("gravity")
    @classmethod
    def _gravity(cls, v):
        if v == "equilibrium":
            return v
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
            raise ValueError('must be a finite number >= 0 or "equilibrium"')
        return float(v)

    @model_validator(mode="after")
    def _consistent(self, info):
        context = info.context or {}
        if self.initial_conditions is None:
            if self.body is None:
                need = 'is required: one [[body]] table per star, or initial_conditions = "FILE.h5"'
                raise _KeyError("body", None, need)
            if self.smoothing_length == "file":
                raise _KeyError("smoothing_length", "file", "takes h from initial_conditions; give that file")
        else:
            if self.body is not None:
                raise _KeyError(
                    "initial_conditions", self.initial_conditions, "replaces the [[body]] tables; give one or the other"
                )
            self.body = []
            path = Path(self.initial_conditions).expanduser()
            if not path.is_absolute() and context.get("base") is not None:
                path = Path(context["base"]) / path
            self.initial_conditions = str(path.resolve())
            if context.get("read_files", True):
                self._read_initial_conditions()
        if self.gamma is None:
            self.gamma = 1.0 + 1.0 / self.n
        elif self.eos == "polytropic" and self.gamma != 1.0 + 1.0 / self.n:
            raise _KeyError(
                "gamma",
                self.gamma,
                f'is set by n for eos = "polytropic" (1 + 1/n = {1.0 + 1.0 / self.n:g}); '
                'give gamma only with eos = "adiabatic"',
            )
        if self.beta is None:
            self.beta = 2.0 * self.alpha
        for key in ("viscosity_switch", "balsara"):
            if getattr(self, key) not in ("none", False) and self.viscosity == "none":
                raise _KeyError(key, getattr(self, key), 'needs viscosity = "monaghan"')
        if self.viscosity_switch == "none":
            for key in ("alpha_min", "alpha_max"):
                if getattr(self, key) is not None:
                    raise _KeyError(key, getattr(self, key), "is only used with a viscosity_switch")
        else:
            if self.alpha_max is None:
                self.alpha_max = self.alpha
            if self.alpha_min is None:
                self.alpha_min = min(0.1 if self.viscosity_switch == "morris_monaghan" else 0.0, self.alpha_max)
            if self.alpha_min > self.alpha_max:
                raise _KeyError("alpha_min", self.alpha_min, f"must be <= alpha_max ({self.alpha_max:g})")
        if self.conductivity and self.eos != "adiabatic":
            raise _KeyError("conductivity", True, 'needs eos = "adiabatic" (a polytrope has no u to conduct)')
        if self.dt == "courant":
            for key in ("t_end", "output_interval"):
                if getattr(self, key) is None:
                    raise _KeyError(key, None, 'is required with dt = "courant" (runs are bounded in time)')
            for key in ("steps", "output_every"):
                if key in self.model_fields_set:
                    raise _KeyError(key, getattr(self, key), 'is for a fixed dt; with dt = "courant" use t_end')
            if self.output_interval > self.t_end:
                raise _KeyError("output_interval", self.output_interval, f"must be <= t_end ({self.t_end:g})")
            if self.smoothing_length == "report":
                raise _KeyError(
                    "smoothing_length", "report", 'eq. (16) needs a numeric dt; give a number with dt = "courant"'
                )
        else:
            for key in ("t_end", "output_interval"):
                if getattr(self, key) is not None:
                    raise _KeyError(key, getattr(self, key), 'is for dt = "courant"; a fixed dt uses steps')
            if self.output_every > self.steps and "output_every" not in self.model_fields_set:
                self.output_every = self.steps  # the default, for a run shorter than it
            if self.output_every > self.steps:
                raise _KeyError("output_every", self.output_every, f"must be <= steps ({self.steps})")
        if self.timed:
            key, count, span = "output_interval", self.t_end / self.output_interval, f"to t_end = {self.t_end:g}"
        else:
            key, count, span = "output_every", self.steps / self.output_every, f"of {self.steps} steps"
        if count > MAX_SNAPSHOTS:
            raise _KeyError(
                key, getattr(self, key), f"gives {count:.3g} snapshots {span}; at most {MAX_SNAPSHOTS} (a larger {key})"
            )
        rows = self.steps / self.diagnostics_every if self.diagnostics_every and not self.timed else 0
        if rows > MAX_DIAGNOSTIC_ROWS:
            raise _KeyError(
                "diagnostics_every", self.diagnostics_every,
                f"gives {rows:.3g} rows of diagnostics of {self.steps} steps; at most {MAX_DIAGNOSTIC_ROWS} (a "
                "larger diagnostics_every)",
            )  # fmt: skip
        for i, b in enumerate(self.body):
            if b.shape == "box":
                for key in ("lower", "upper"):
                    value = getattr(b, key)
                    if value is None:
                        raise _KeyError(f"body[{i}].{key}", None, 'is required with shape = "box"')
                    if len(value) != self.dim:
                        raise _KeyError(f"body[{i}].{key}", value, f"must have dim = {self.dim} components")
                if not all(lo < hi for lo, hi in zip(b.lower, b.upper, strict=True)):
                    raise _KeyError(f"body[{i}].upper", b.upper, f"must exceed lower = {b.lower} in every component")
                if b.lattice != "random":
                    counts = box_lattice_counts(b.lower, b.upper, b.n_particles, b.lattice)
                    if math.prod(counts) != b.n_particles:
                        raise _KeyError(
                            f"body[{i}].n_particles",
                            b.n_particles,
                            f"does not fill a {b.lattice} lattice of this box; {_count(math.prod(counts))} would "
                            f"({' x '.join(map(_count, counts))})",
                        )
                if b.center is None:
                    b.center = [0.5 * (lo + hi) for lo, hi in zip(b.lower, b.upper, strict=True)]
            else:
                for key in ("lower", "upper"):
                    if getattr(b, key) is not None:
                        raise _KeyError(f"body[{i}].{key}", getattr(b, key), 'is only used with shape = "box"')
            for key in ("center", "velocity"):
                value = getattr(b, key)
                if value is None:
                    setattr(b, key, [0.0] * self.dim)
                elif len(value) != self.dim:
                    raise _KeyError(f"body[{i}].{key}", value, f"must have dim = {self.dim} components")
            _check_resolvable(i, b, self.dim)
        for i, b in enumerate(self.body):
            if b.internal_energy is not None and self.eos != "adiabatic":
                raise _KeyError(f"body[{i}].internal_energy", b.internal_energy, 'is only used with eos = "adiabatic"')
        if self.initial_conditions is not None and self._ic is None and self.gravity == "equilibrium":
            raise _KeyError("gravity", "equilibrium", "needs the initial_conditions file read (give g as a number)")
        try:
            g = self.resolved_gravity()
            if not math.isfinite(g):
                raise OverflowError
        except (OverflowError, ZeroDivisionError, ValueError):
            raise _KeyError(
                "gravity",
                self.gravity,
                f"eq. (22) overflows for M = {self.total_mass:g}, R = {self._radius():g}, k = {self.k:g}, "
                f"n = {self.n:g}; give g as a number or change those",
            ) from None
        if self._ic is not None:
            # resolved now, so that a restart (which never reads the file) runs the same physics
            self.gravity = g
            if self.smoothing_length == "report" and isinstance(self.dt, float):
                self.smoothing_length = self.resolved_h()
        if self.smoothing_length != "adaptive":
            if self.eta is not None:
                raise _KeyError("eta", self.eta, 'is only used with smoothing_length = "adaptive"')
        elif self.eta is None:
            self.eta = KERNELS[self.kernel].eta
        if self.h_max is not None and not self.adaptive_h:
            raise _KeyError("h_max", self.h_max, 'is only used with smoothing_length = "adaptive"')
        if self.adaptive_h and self.h_max is None:
            # (a runaway particle must not grow a support that spans the domain)
            self.h_max = 10.0 * self.starting_h_max()
        elif self.adaptive_h and (self.body or self._ic is not None) and self.h_max < (start := self.resolved_h()):
            # (a restart does not read initial_conditions: its h_max was checked when the run started)
            raise _KeyError("h_max", self.h_max, f"is below every starting h (the smallest is {start:.3g})")
        if self._ic is not None and isinstance(self.smoothing_length, float):
            spacing = self._ic.spacing(self.dim)
            if not H_SPACINGS[0] <= self.smoothing_length / spacing <= H_SPACINGS[1]:
                raise _KeyError(
                    "smoothing_length",
                    self.smoothing_length,
                    f"is {self.smoothing_length / spacing:.3g} mean nearest-neighbour distances ({spacing:.3g}) of "
                    f"initial_conditions; allowed {H_SPACINGS[0]:g} to {H_SPACINGS[1]:g}",
                )
        if self.body and (self.smoothing_length not in ("report", "adaptive") or isinstance(self.dt, float)):
            h = self.resolved_h()
            for i, b in enumerate(self.body):
                spacing = (body_volume(b, self.dim) / b.n_particles) ** (1.0 / self.dim)  # (finite: checked)
                if not H_SPACINGS[0] <= h / spacing <= H_SPACINGS[1]:
                    raise _KeyError(
                        "smoothing_length",
                        self.smoothing_length,
                        f"gives h = {h:.3g}, {h / spacing:.3g} mean spacings of body[{i}] ({spacing:.3g}); "
                        f"allowed {H_SPACINGS[0]:g} to {H_SPACINGS[1]:g} spacings (SPH needs neighbours, "
                        "and a few thousand at most)",
                    )
        if not self.allow_overlap:
            for i, a in enumerate(self.body):
                for j in range(i):
                    b = self.body[j]
                    if a.shape == "ball" and b.shape == "ball":
                        d = math.dist(a.center, b.center)
                        if d < a.radius + b.radius:
                            raise _KeyError(
                                f"body[{i}].center",
                                a.center,
                                f"overlaps body[{j}] (distance {d:g} < radii sum {a.radius + b.radius:g}); "
                                "move it or set allow_overlap = true",
                            )
                    elif _boxes_overlap(_extent(a), _extent(b)):  # touching boxes do not overlap
                        raise _KeyError(
                            f"body[{i}]", f"{a.shape} {_extent(a)}",
                            f"overlaps body[{j}] ({b.shape} {_extent(b)}); move it or set allow_overlap = true",
                        )  # fmt: skip
        return self

    # ---- derived quantities -------------------------------------------------
    def _read_initial_conditions(self):
        from .io.initial import InitialConditionsError, read_initial_conditions

        kern = KERNELS[self.kernel]
        support = kern.support if kern.support is not None else min(self.gaussian_cutoff, 3.0)
        try:
            self._ic = read_initial_conditions(
                self.initial_conditions, self.dim, support, kern.swift_gamma[self.dim - 1]
            )
        except InitialConditionsError as err:
            reason = str(err).removeprefix(f"{self.initial_conditions}: ")
            raise _KeyError("initial_conditions", self.initial_conditions, reason) from None
        if self.smoothing_length == "file" and self._ic.h is None:
            raise _KeyError("smoothing_length", "file", "needs ScaleLengths or SmoothingLengths in initial_conditions")
        if self._ic.u is not None and self.eos != "adiabatic":
            self._ic.u = None  # a polytrope's u follows from rho

    def starting_h_max(self) -> float:
        """Largest starting h of an adaptive run: eta (V / N)^(1/d) of the
        sparsest body, or of initial_conditions the largest h of the file
        (else eta times the mean nearest-neighbour distance)."""
        if self.initial_conditions is not None:
            ic = self.initial_particles
            return float(ic.h.max()) if ic.h is not None else self.eta * ic.spacing(self.dim)
        return max(self.eta * self.body_spacing(b) for b in self.body)

    @property
    def initial_particles(self):
        """The :class:`~toystar.io.initial.InitialConditions` of ``initial_conditions`` (read on first use)."""
        if self.initial_conditions is not None and self._ic is None:
            self._read_initial_conditions()
        return self._ic

    def _radius(self) -> float:
        """R of eq. (22): the first body's radius, or the farthest particle of initial_conditions."""
        if self.initial_conditions is not None:
            return self._ic.radius
        return self.body[0].radius

    @property
    def n_particles(self) -> int:
        if self.initial_conditions is not None:
            return self.initial_particles.n
        return sum(b.n_particles for b in self.body)

    @property
    def total_mass(self) -> float:
        if self.initial_conditions is not None:
            return self.initial_particles.total_mass
        return sum(b.mass for b in self.body)

    @property
    def timed(self) -> bool:
        """True when the step is chosen each step (dt = "courant") and the run ends at t_end."""
        return self.dt == "courant"

    def body_spacing(self, b) -> float:
        """Mean interparticle spacing (V / N)^(1/d) of body ``b``."""
        return (body_volume(b, self.dim) / b.n_particles) ** (1.0 / self.dim)

    @property
    def adaptive_h(self) -> bool:
        """True when every particle's h follows its density (smoothing_length = "adaptive")."""
        return self.smoothing_length == "adaptive"

    def resolved_h(self) -> float:
        """Smoothing length: the number given, or report eq. (16), h = dt / sqrt(N / 1000).

        With "adaptive", the starting h of the densest body:
        eta (m / rho_mean)^(1/d), refined per particle by every force evaluation.
        With initial_conditions, "adaptive" and "file" give the smallest h
        of the file (or eta times the mean nearest-neighbour distance).
        """
        if self.initial_conditions is not None and self.smoothing_length in ("adaptive", "file"):
            ic = self.initial_particles
            if ic.h is not None:
                return float(ic.h.min())
            return self.eta * ic.spacing(self.dim)
        if self.adaptive_h:
            return min(self.eta * self.body_spacing(b) for b in self.body)
        if self.smoothing_length == "report":
            return self.dt / math.sqrt(self.n_particles / 1000.0)
        return float(self.smoothing_length)

    @property
    def scheme(self) -> str:
        """The SPH scheme of :data:`toystar.sph.schemes.SCHEMES` that runs this
        configuration: "report" for the report's physics (polytrope, no
        viscosity, fixed h), "standard" otherwise."""
        if self.eos == "polytropic" and self.viscosity == "none" and not self.adaptive_h:
            return "report"
        return "standard"

    def resolved_gamma(self) -> float:
        """Adiabatic index: ``gamma`` (set to 1 + 1/n when the run file gives none)."""
        return float(self.gamma) if self.gamma is not None else 1.0 + 1.0 / self.n

    def resolved_gravity(self) -> float:
        """g: the number given, or eq. (22) with the total mass and the first body's radius."""
        if self.gravity == "equilibrium":
            from .exact.polytrope import equilibrium_gravity

            return equilibrium_gravity(self.total_mass, self._radius(), self.k, self.n, self.dim)
        return float(self.gravity)

    def to_dict(self) -> dict:
        """The resolved configuration (defaults filled in) as plain TOML-able data."""
        data = self.model_dump(exclude_none=True)
        if self.timed:  # the step count is not a key of a time-bounded run
            del data["steps"], data["output_every"]
        if self.initial_conditions is not None:  # the file replaces the bodies
            del data["body"]
        return data


#: the most snapshots a run may write (steps / output_every, t_end /
#: output_interval): beyond, a run is a folder of a million files, which
#: is a slip of the run file rather than a plan
MAX_SNAPSHOTS = 100_000

#: allowed h in mean interparticle spacings of each body: below, particles
#: have no neighbours and the density is a sum of spikes; above, every
#: particle interacts with most of the others
H_SPACINGS = (0.05, 1000.0)


def box_lattice_counts(lower, upper, n, kind="cubic"):
    """Points per axis of a lattice of about n points filling the box:
    round(L_a / (s f_a)) with s the spacing of n points in the volume V
    (s^d = V / n for "cubic", s^d HEX_CELL = V / n for "hexagonal") and f_a
    the lattice's step along axis a in units of s (1, or
    :func:`toystar.initial_conditions.hex_steps`)."""
    from .initial_conditions import HEX_CELL, hex_steps

    lengths = [hi - lo for lo, hi in zip(lower, upper, strict=True)]
    dim = len(lengths)
    cell, steps = (1.0, [1.0] * dim) if kind == "cubic" else (HEX_CELL[dim], hex_steps(dim))
    s = (math.prod(lengths) / n / cell) ** (1.0 / dim)
    return [max(1, round(length / (s * f))) for length, f in zip(lengths, steps, strict=True)]


def _count(k):
    """An integer as it reads: in full up to a billion, then as 1.23e+15."""
    return str(k) if k < 10**9 else f"{k:.3g}"


#: a body's farthest point from the origin at most this many of its particle
#: spacings away: there double precision resolves a separation to 2.2e-16 x
#: 4.5e9 = 1e-6 spacings, so the pair distances (and forces) keep six digits
MAX_SPACINGS_OUT = 4.5e9


def _check_resolvable(i, b, dim):
    """Refuse a body so far from the origin that double precision cannot
    resolve its particles' separations (they would round onto a few points)."""
    lower, upper = _extent(b)
    far = max(abs(x) for x in lower + upper)
    spacing = (body_volume(b, dim) / b.n_particles) ** (1.0 / dim)
    if spacing == 0.0 or not math.isfinite(spacing):
        key = "upper" if b.shape == "box" else "radius"
        raise _KeyError(f"body[{i}].{key}", getattr(b, key), "is too small or too large to place particles in")
    if far > MAX_SPACINGS_OUT * spacing:
        key = "lower" if b.shape == "box" else "center"
        raise _KeyError(
            f"body[{i}].{key}",
            getattr(b, key),
            f"puts particles {far:.3g} from the origin, {far / spacing:.2g} particle spacings ({spacing:.3g}); "
            f"at most {MAX_SPACINGS_OUT:.2g} spacings, where double precision still resolves a millionth of one "
            "(move the bodies nearer the origin)",
        )


def _extent(b):
    """Bounding box (lower, upper) of a body."""
    if b.shape == "box":
        return (list(b.lower), list(b.upper))
    return ([c - b.radius for c in b.center], [c + b.radius for c in b.center])


def _boxes_overlap(a, b):
    """Whether two bounding boxes share a volume (touching faces do not)."""
    return all(lo_a < hi_b and lo_b < hi_a for lo_a, hi_a, lo_b, hi_b in zip(a[0], a[1], b[0], b[1], strict=True))


def body_volume(b, dim):
    """Volume (area, length) of a body's shape."""
    if b.shape == "box":
        return math.prod(hi - lo for lo, hi in zip(b.lower, b.upper, strict=True))
    return {1: 2.0 * b.radius, 2: math.pi * b.radius**2, 3: 4.0 / 3.0 * math.pi * b.radius**3}[dim]


class _KeyError(ValueError):
    """Raised inside validators to name a nested key precisely."""

    def __init__(self, key, value, allowed):
        super().__init__(allowed)
        self.key, self.value, self.allowed = key, value, allowed


def _loc(loc) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out


def _format(source, key, value, allowed) -> str:
    return f"{source}: key '{key}' = {value!r}: {allowed}"


def _format_validation(err: ValidationError, data: dict, source: str) -> str:
    e = err.errors()[0]
    ctx = e.get("ctx") or {}
    inner = ctx.get("error")
    if isinstance(inner, _KeyError):
        return _format(source, inner.key, inner.value, inner.allowed)
    loc = tuple(p for p in e["loc"] if not (isinstance(p, str) and p.startswith("function-")))
    key = _loc(loc)
    if e["type"] == "extra_forbidden":
        allowed = sorted((Body if "body" in loc[:1] and len(loc) > 1 else RunConfig).model_fields)
        close = difflib.get_close_matches(str(loc[-1]), allowed, n=1, cutoff=0.75)
        hint = f"; did you mean '{close[0]}'?" if close else ""
        return f"{source}: unknown key '{key}'{hint} (allowed keys: {', '.join(allowed)})"
    if e["type"] == "missing":
        return f"{source}: required key '{key}' is missing"
    msg = e["msg"]
    bounds = {
        "greater_than": ("gt", "greater than"),
        "greater_than_equal": ("ge", "greater than or equal to"),
        "less_than": ("lt", "less than"),
        "less_than_equal": ("le", "less than or equal to"),
    }
    if e["type"] in bounds and bounds[e["type"]][0] in ctx:
        name, words = bounds[e["type"]]
        msg = f"input should be {words} {float(ctx[name]):g}"
    if msg.startswith("Value error, "):
        msg = msg[len("Value error, ") :]
    return _format(source, key, e.get("input"), msg[0].lower() + msg[1:])


_BODY_KEY = re.compile(r"^body\[(\d+)\]\.(\w+)$")


def set_key(data: dict, key: str, value):
    """Set run-file key ``key`` of ``data`` (a run-file dictionary, changed in
    place) to ``value``; ``body[i].key`` sets key of the i-th [[body]] table.
    Raises :class:`ConfigError` for a body index that does not exist."""
    m = _BODY_KEY.match(key)
    if m is None:
        data[key] = copy.deepcopy(value)
        return
    i, sub = int(m.group(1)), m.group(2)
    bodies = data.get("body")
    if not isinstance(bodies, list) or i >= len(bodies):
        count = len(bodies) if isinstance(bodies, list) else 0
        tables = "1 [[body]] table, body 0" if count == 1 else f"{count} [[body]] tables, numbered from 0"
        raise ConfigError(f"{key}: there is no body {i} (the run file has {tables})")
    bodies[i] = dict(bodies[i])
    bodies[i][sub] = copy.deepcopy(value)


def parse_config(data: dict, source: str = "run file", base=None, read_files=True) -> RunConfig:
    """Validate a run-file dictionary; raise :class:`ConfigError` on the first problem.

    ``base``: folder that a relative ``initial_conditions`` path is relative
    to (the run file's; default the working directory). ``read_files``:
    read and check that file now (a restart, which starts from a
    snapshot, does not need it)."""
    try:
        return RunConfig.model_validate(data, context={"base": base, "read_files": read_files})
    except ValidationError as err:
        raise ConfigError(_format_validation(err, data, source)) from None


def load_config(path, overrides=None) -> RunConfig:
    """Read and validate a TOML run file; ``overrides`` (a dict of run-file
    keys, ``body[i].key`` for one body's, to values) replace its keys first,
    as ``toystar run --set`` does, and messages name them."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as err:
        raise ConfigError(f"{path}: cannot read run file ({err.strerror})") from None
    return loads_config(text, str(path), base=path.parent, overrides=overrides)


def with_overrides(data: dict, overrides: dict, source: str = "run file", base=None) -> RunConfig:
    """The run-file dictionary ``data`` (left unchanged) with ``overrides``
    ({key: value}, :func:`set_key`'s keys) set, validated; messages name
    the source and the overrides: "star.toml with n = 1.5: ..."."""
    data = copy.deepcopy(data)
    for key, value in overrides.items():
        set_key(data, key, value)
    return parse_config(data, f"{source} with {overrides_label(overrides)}" if overrides else source, base=base)


def overrides_label(overrides: dict) -> str:
    """``n = 1.5, body[0].velocity = [1, 0]``: overrides as messages name them."""
    return ", ".join(f"{k} = {json.dumps(v)}" for k, v in overrides.items())


_BARE_WORD = re.compile(r"^[A-Za-z_.~/][A-Za-z0-9_.~/+-]*$")  # a word or a path


def parse_setting(text: str, option="--set"):
    """``KEY=VALUE`` (of ``toystar run --set``; ``option`` names it in
    messages) as (key, value): VALUE is a TOML value (``1.5``,
    ``"adaptive"``, ``true``, ``[1.0, 0.0]``), or a bare word, read as a
    string (``kernel=quintic``)."""
    key, sep, raw = (part.strip() for part in text.partition("="))
    if not sep or not key or not raw:
        example = "n=[1.0, 1.5]" if option == "--axis" else "n=1.5, kernel=quintic or body[0].velocity=[1, 0]"
        raise ConfigError(f"{option} {text!r}: expected KEY=VALUE, e.g. {example}")
    value = _setting_value(raw)
    if value is None:
        raise ConfigError(
            f'{option} {key}={raw}: not a TOML value (a number, a word or "text", true or false, a list [a, b])'
        )
    return key, value


def _setting_value(raw):
    """A TOML value, a bare word (a string), or a flat list of either (``[cubic, quintic]``); None if none."""
    try:
        return tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        pass
    if _BARE_WORD.match(raw):
        return raw
    inner = raw[1:-1].strip() if raw.startswith("[") and raw.endswith("]") else None
    if inner and "[" not in inner and "]" not in inner:
        items = [_setting_value(item.strip()) for item in inner.split(",")]
        return None if any(item is None for item in items) else items
    return None


def loads_config(text: str, source: str = "run file", base=None, read_files=True, overrides=None) -> RunConfig:
    """Parse and validate TOML text; malformed TOML reports line and column.
    ``overrides``: keys set first (:func:`with_overrides`)."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"{source}: malformed TOML: {err}") from None
    if overrides:
        return with_overrides(data, overrides, source, base)
    return parse_config(data, source, base, read_files)


def dumps_config(cfg: RunConfig) -> str:
    """The resolved configuration as TOML text (round-trips through :func:`loads_config`)."""
    import tomli_w

    return tomli_w.dumps(cfg.to_dict())
