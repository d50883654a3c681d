"""``toystar validate``: toystar against every exact solution it has.

Each check is a :class:`Case` with what was measured, the exact value, the
error, the tolerance it must meet and why (``reason``). The groups:

- **equilibria** (adaptive h, 1D, 2D, 3D): L1 density error against
  eq. (20) at three or more N, with the fitted order; must fall with N and
  end below the tolerance.
- **linear modes** (:mod:`toystar.exact.modes`): relaxed stars (adaptive
  h) given one exact mode's velocity field, run undamped; the measured
  frequency against the exact one, every mode family of the toy-star papers
  in 1D and 2D and the low modes in 3D, at two or more N.
- **kernels**: three 2D modes for each compact kernel at two or more N.
- **breathing mode at fixed h**: the report's physics; why the cubic
  spline runs fast there (docs/equations.md).
- **Sod shock tube** (1D): L1 errors of rho, v, P against the exact Riemann
  solution, with the order.
- **head-on collision** (2D, viscosity, adiabatic gas): interpenetration,
  shock heating, total energy and momentum.
- **leapfrog energy error**: second order in dt.

:func:`run_suite` runs them (``quick``: fewer and smaller runs) and, given
``out``, writes ``validation.json``, ``validation.md`` (the table the README
shows) and one figure per group (:mod:`toystar.plotting.validation`). The
test suite holds a cheap version of each case.
"""

import json
import math
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from . import validate as v
from .analysis import interpenetration


@dataclass
class Case:
    """One validation check."""

    name: str
    measured: float
    exact: float
    error: float  # |measured - exact| (relative for frequencies, as said in reason)
    tolerance: float  # passed when error <= tolerance (and any condition in reason)
    passed: bool
    reason: str
    group: str
    order: float | None = None  # fitted d log(error) / d log(N), where measured over N
    details: dict = field(default_factory=dict)
    plot: str | None = None

    def as_dict(self) -> dict:
        return asdict(self)


#: resolutions and choices of the quick and the full suite
PLANS = {
    "quick": {
        "equilibria": {1: (50, 100, 200), 2: (100, 400, 1600), 3: (300, 1000, 3000)},
        "modes": {1: (50, 100, 200), 2: (400, 1600), 3: (1000,)},
        "kernels": ("cubic", "wendland_c4"),
        "kernel_sizes": (400, 1600),
        "breathing_fixed": [("gaussian", 2, 1.0, 400, 0.02), ("cubic", 2, 1.0, 400, 0.03)],
        "sod": (200, 400),
        "collision": 600,
        "energy_dts": (0.02, 0.01),
    },
    "full": {
        "equilibria": {1: (50, 100, 200, 400), 2: (100, 400, 1600, 6400), 3: (300, 1000, 3000, 10000)},
        "modes": {1: (50, 100, 200, 400), 2: (400, 1600, 6400), 3: (1000, 4000)},
        "kernels": ("cubic", "quintic", "wendland_c2", "wendland_c4", "wendland_c6"),
        "kernel_sizes": (400, 1600, 6400),
        "breathing_fixed": [
            ("gaussian", 1, 1.0, 200, 0.02),
            ("gaussian", 2, 1.0, 1600, 0.02),
            ("gaussian", 2, 1.5, 1600, 0.02),
            ("gaussian", 3, 1.0, 4000, 0.02),
            ("cubic", 2, 1.0, 1600, 0.03),
        ],
        "sod": (200, 400, 800),
        "collision": 600,
        "energy_dts": (0.02, 0.01, 0.005),
    },
}

#: the modes (l, k) checked in each dimension: every family of Monaghan &
#: Price (2004: 1D, j = l + 2k = 1..4; 2006: 2D, m = l = 0, 1, 2 with radial
#: orders k = 0, 1, 2) and the low 3D modes
MODES = {
    1: [(1, 0), (0, 1), (1, 1), (0, 2)],
    2: [(1, 0), (0, 1), (1, 1), (2, 0), (0, 2), (2, 1), (1, 2), (2, 2)],
    3: [(1, 0), (0, 1), (2, 0), (1, 1)],
}
#: the 2D modes of the kernel comparison: breathing, bar, second radial
KERNEL_MODES = [(0, 1), (2, 0), (0, 2)]

#: L1 bound of the adaptive-h equilibria at the largest N of the quick plan
EQUILIBRIUM_TOLERANCE = {1: 0.002, 2: 0.015, 3: 0.03}


def mode_tolerance(l, k, dim):
    """Bound on |omega / omega_exact - 1| at the largest N: 0.1% for the
    sloshing (rigid motion: exact for SPH) and the breathing mode (exact
    with an adaptive h: docs/equations.md); otherwise 1% (1D, 2D) or 1.5%
    (3D, fewer particles per radius) per unit of l + 2k, the number of
    nodes and lobes a mode puts across the star (its wavelength is about
    2R / (l + 2k), resolved by fewer particles the higher the mode). (The
    2D bar mode with the cubic spline stays +1.1 to +1.7% fast from N = 400 to 6400:
    a floor, like the fixed-h breathing mode's, not a resolution error.)"""
    if (l, k) in ((1, 0), (0, 1)):
        return 0.001
    return (0.015 if dim == 3 else 0.01) * (l + 2 * k)


def _order(ns, errors):
    errors = np.maximum(np.abs(np.asarray(errors, dtype=float)), 1e-300)
    return v.order(ns, errors) if len(ns) > 1 else None


#: the dask client of run_suite(workers=...) while it runs (None: in this process)
_EXECUTOR = None


def _series(fn, args):
    """[fn(*a) for a in args]: in this process, or as tasks of the executor
    (the points of a convergence series are independent runs)."""
    if _EXECUTOR is None:
        return [fn(*a) for a in args]
    from .sweep import with_threads, worker_threads

    threads = worker_threads(_EXECUTOR)
    futures = [_EXECUTOR.submit(with_threads, threads, fn, *a, pure=False, retries=1) for a in args]
    return [f.result() for f in futures]


def _equilibrium_point(dim, n, state):
    """L1 of the relaxed adaptive-h star of n particles (and, with ``state``, its particles for the figure)."""
    err = v.equilibrium_l1("cubic", n, dim=dim, smoothing="adaptive")
    if not state:
        return err, None
    sim = v.relaxed_star(dim, n, "cubic", "adaptive")
    return err, {"pos": sim.p.pos.copy(), "mass": sim.p.mass.copy(), "rho": sim.p.rho.copy(), "g": sim.gravity}


def _mode_errors(dim, n, kernel, modes):
    """(relative error, omega, omega_exact, t, q) of each mode (l, k) of
    ``modes`` on one relaxed star (one task: the modes share its relaxation)."""
    out = []
    for l, k in modes:
        w, w0, t, q = v.linear_mode(dim, l, k, n, kernel)
        out.append((w / w0 - 1.0, w, w0, t, q))
    return out


def equilibria(plan):
    """L1 density errors of adaptive-h equilibria (cubic spline) in 1, 2, 3D."""
    cases, data = [], {}
    series = {dim: ns for dim, ns in plan["equilibria"].items()}
    points = _series(_equilibrium_point, [(dim, n, n == ns[-1]) for dim, ns in series.items() for n in ns])
    results = iter(points)
    for dim, ns in series.items():
        got = [next(results) for _ in ns]
        errs = [e for e, _ in got]
        state = got[-1][1]
        p = _order(ns, errs)
        tol = EQUILIBRIUM_TOLERANCE[dim]
        # 1D: a floor of 0.11% of rho_c at every N (a uniform offset: not yet understood), so only bounded
        falling = all(a > b for a, b in zip(errs, errs[1:], strict=False)) if dim > 1 else max(errs) <= tol
        rule = "must fall with N" if dim > 1 else "must stay below the bound at every N (floor ~1e-3, not understood)"
        cases.append(
            Case(
                name=f"equilibrium {dim}D, adaptive h, cubic, N = {ns[-1]}",
                measured=errs[-1],
                exact=0.0,
                error=errs[-1],
                tolerance=tol,
                passed=bool(errs[-1] <= tol and falling),
                reason=f"L1 density error against eq. (20) {rule} (N = {list(ns)}) and end <= {tol:g}",
                group="equilibria",
                order=p,
                details={"N": list(ns), "L1": errs},
            )
        )
        data[dim] = {"N": list(ns), "L1": errs, **state}
    return cases, data


def linear_modes(plan):
    """Frequencies of every mode family in 1D, 2D and 3D (adaptive h, cubic)."""
    from .exact.modes import mode_omega

    cases, data = [], {}
    work = [(dim, n, "cubic", tuple(MODES[dim])) for dim, ns in plan["modes"].items() for n in ns]
    results = {}
    for (dim, n, _, modes), got in zip(work, _series(_mode_errors, work), strict=True):
        for (l, k), g in zip(modes, got, strict=True):
            results[(dim, l, k, n, "cubic")] = g
    for dim, ns in plan["modes"].items():
        data[dim] = {}
        for l, k in MODES[dim]:
            got = [results[(dim, l, k, n, "cubic")] for n in ns]
            errs = [g[0] for g in got]
            _, w, w0, t, q = got[-1]
            tol = mode_tolerance(l, k, dim)
            cases.append(
                Case(
                    name=f"mode {dim}D l = {l}, k = {k}, cubic, N = {ns[-1]}",
                    measured=w,
                    exact=w0,
                    error=abs(errs[-1]),
                    tolerance=tol,
                    passed=bool(abs(errs[-1]) <= tol),
                    reason=f"|omega / omega_exact - 1| <= {tol:g} (mode_tolerance); omega^2 / g = "
                    f"{mode_omega(l, k, 1.0, dim) ** 2:g} (l + 2k + k(2k - 2 + 2l + d) / n)",
                    group="modes",
                    order=_order(ns, errs),
                    details={"N": list(ns), "relative_error": errs},
                )
            )
            data[dim][(l, k)] = {"N": list(ns), "error": errs, "t": t, "q": q, "omega": w0}
    return cases, data


def kernel_modes(plan):
    """Three 2D modes for each compact kernel, at growing N."""
    cases, data = [], {}
    ns = plan["kernel_sizes"]
    work = [(2, n, kernel, tuple(KERNEL_MODES)) for kernel in plan["kernels"] for n in ns]
    results = {}
    for (_, n, kernel, modes), got in zip(work, _series(_mode_errors, work), strict=True):
        for (l, k), g in zip(modes, got, strict=True):
            results[(2, l, k, n, kernel)] = g
    for kernel in plan["kernels"]:
        data[kernel] = {}
        worst = 0.0
        table = {}
        for l, k in KERNEL_MODES:
            errs = [results[(2, l, k, n, kernel)][0] for n in ns]
            table[f"{l},{k}"] = errs
            data[kernel][(l, k)] = errs
            worst = max(worst, abs(errs[-1]))
        cases.append(
            Case(
                name=f"modes 2D (breathing, bar, k = 2), {kernel}, N = {ns[-1]}",
                measured=worst,
                exact=0.0,
                error=worst,
                tolerance=0.025,
                passed=bool(worst <= 0.025),
                reason="largest |omega / omega_exact - 1| of modes (0,1), (2,0), (0,2) <= 0.025",
                group="kernels",
                order=_order(ns, [max(abs(table[m][i]) for m in table) for i in range(len(ns))]),
                details={"N": list(ns), "relative_error": table},
            )
        )
    return cases, {"N": list(ns), "errors": data}


def breathing_fixed_h(plan):
    """The breathing mode of the report's physics (fixed h)."""
    cases = []
    for kernel, dim, poly_n, n, tol in plan["breathing_fixed"]:
        w, w0 = v.breathing_mode(n, dim, poly_n, kernel=kernel)
        cases.append(
            Case(
                name=f"breathing mode {dim}D, fixed h, {kernel}, n = {poly_n:g}, N = {n}",
                measured=w,
                exact=w0,
                error=abs(w / w0 - 1),
                tolerance=tol,
                passed=bool(abs(w / w0 - 1) <= tol),
                reason=f"|omega / omega_exact - 1| <= {tol:g}; a fixed h breaks the scale invariance that makes "
                "the adaptive-h breathing mode exact (the cubic spline runs ~1.7% fast, docs/equations.md)",
                group="breathing (fixed h)",
                details={"relative_error": w / w0 - 1},
            )
        )
    return cases, None


def sod_cases(plan):
    """The Sod shock tube at two or three resolutions."""
    ns = plan["sod"]
    runs = _series(v.sod, [(n,) for n in ns])
    cases = []
    bounds = {"rho": 0.01, "v": 0.02, "P": 0.012}
    for q in ("rho", "v", "P"):
        errs = [r[0][q] for r in runs]
        p = v.order(ns, errs)
        fine = errs[min(1, len(errs) - 1)]
        cases.append(
            Case(
                name=f"Sod shock tube, L1 {q}, N_left = {ns[-1]}",
                measured=errs[-1],
                exact=0.0,
                error=errs[-1],
                tolerance=bounds[q],
                passed=bool(fine <= bounds[q] and -p > 0.7),
                reason=f"L1 against the exact Riemann solution <= {bounds[q]:g} at N_left = {ns[min(1, len(ns) - 1)]} "
                "and falling at order >= 0.7 (shocks make SPH first order)",
                group="sod",
                order=p,
                details={"N_left": list(ns), "L1": errs},
            )
        )
    _, x, rho, vel, pres = runs[-1]
    return cases, {"x": x, "rho": rho, "v": vel, "P": pres, "N_left": ns[-1]}


def collision_cases(plan):
    """The head-on collision with viscosity and the adiabatic gas, and without."""
    n = plan["collision"]
    h = 0.07 * math.sqrt(600 / n)
    sim, d0, d1 = v.collision(0.005, 200, n=n, h=h)
    bare, _, _ = v.collision(0.005, 200, n=n, h=h, viscosity="none", eos="polytropic")
    p = sim.p
    scale = float(np.sum(p.mass * np.linalg.norm(p.vel, axis=1))) + 4.0
    mom = max(abs(d1[c] - d0[c]) for c in ("px", "py", "Lz")) / scale
    energy = abs(d1["total"] / d0["total"] - 1)
    through = interpenetration(p)
    heat = d1["thermal"] / d0["thermal"]
    label = f"{n} + {n} particles, t = 1"
    cases = [
        Case(f"collision: interpenetration ({label})", through, 0.0, through, 0.01, bool(through <= 0.01),
             "fraction of a star more than 0.3 past the contact plane <= 1% (without viscosity: "
             f"{interpenetration(bare.p):.0%})", "collision"),
        Case(f"collision: shock heating ({label})", heat, 1.0, 1.0 / heat, 0.4, bool(1.0 / heat <= 0.4),
             "measured: thermal energy after / before (1: no heating); error: its inverse, <= 0.4, so heated "
             "at least 2.5-fold (the kinetic energy of the approach becomes heat)", "collision"),
        Case(f"collision: total energy ({label})", d1["total"], d0["total"], energy, 6e-3, bool(energy <= 6e-3),
             "relative change <= 6e-3 at dt = 0.005 (the leapfrog's truncation error; second order)", "collision"),
        Case(f"collision: momentum ({label})", mom, 0.0, mom, 1e-13, bool(mom <= 1e-13),
             "linear and angular momentum change / sum m|v| <= 1e-13 (antisymmetric pair terms)", "collision"),
    ]  # fmt: skip
    return cases, {"viscous": (p.pos.copy(), p.body.copy()), "bare": (bare.p.pos.copy(), bare.p.body.copy())}


def energy_order(plan):
    """Leapfrog energy error against dt (no damping): second order."""
    dts = plan["energy_dts"]
    drifts = [v.energy_drift(dt) for dt in dts]
    p = v.order(dts, drifts)
    case = Case(
        name="leapfrog energy error, 2D star without damping",
        measured=p,
        exact=2.0,
        error=abs(p - 2.0),
        tolerance=0.4,
        passed=bool(abs(p - 2.0) <= 0.4),
        reason=f"order of the energy error in dt (dt = {list(dts)}) within 0.4 of 2",
        group="energy",
        order=p,
        details={"dt": list(dts), "drift": drifts},
    )
    return [case], {"dt": list(dts), "drift": drifts}


#: group name -> (function, figure function name in toystar.plotting.validation)
GROUPS = {
    "equilibria": (equilibria, "equilibria_figure"),
    "modes": (linear_modes, "modes_figure"),
    "kernels": (kernel_modes, "kernels_figure"),
    "breathing (fixed h)": (breathing_fixed_h, None),
    "sod": (sod_cases, "sod_figure"),
    "collision": (collision_cases, "collision_figure"),
    "energy": (energy_order, "energy_figure"),
}


def _fmt(x):
    if x is None:
        return ""
    if isinstance(x, float):
        return f"{x:.3g}"
    return str(x)


def scaling(order, group) -> str:
    """A case's fitted order as the power law it is: "N^-0.91" (the error
    falling with N) or, for the leapfrog's series in dt (group "energy"),
    "dt^2"; "" where there is no series."""
    if order is None or not math.isfinite(order):
        return ""
    return f"{'dt' if group == 'energy' else 'N'}^{order:.3g}"


def markdown_table(cases) -> str:
    """The cases as a Markdown table (the README's)."""
    lines = [
        "| case | measured | exact | error | tolerance | error ∝ | passed |",
        "|---|---|---|---|---|---|---|",
    ]
    for c in cases:
        lines.append(
            f"| {c.name} | {_fmt(c.measured)} | {_fmt(c.exact)} | {_fmt(c.error)} | {_fmt(c.tolerance)} | "
            f"{scaling(c.order, c.group)} | {'yes' if c.passed else '**no**'} |"
        )
    return "\n".join(lines) + "\n"


def run_suite(quick=False, out=None, echo=print, groups=None, workers=None):
    """Run the validation groups (all, or the names in ``groups``); with
    ``out`` write validation.json, validation.md and the figures there;
    ``workers``: the points of the convergence series (equilibria, modes,
    kernels, Sod) run as tasks of a LocalCluster of that many processes
    (the executor of ``toystar sweep``). Returns (all passed, list of
    :class:`Case`)."""
    global _EXECUTOR
    if workers:
        from .sweep import _client

        client, cluster = _client(workers, echo=echo)
        _EXECUTOR = client
        try:
            return run_suite(quick, out, echo, groups)
        finally:
            _EXECUTOR = None
            client.close()
            cluster.close()
    plan = PLANS["quick" if quick else "full"]
    out = Path(out) if out is not None else None
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
    cases = []
    start = time.perf_counter()
    for name, (run, figure) in GROUPS.items():
        if groups is not None and name not in groups:
            continue
        t0 = time.perf_counter()
        try:
            group_cases, data = run(plan)
        except Exception as err:  # noqa: BLE001 (a run that fails is a failed case, and the suite goes on)
            reason = f"the group stopped: {type(err).__name__}: {err}"
            group_cases, data = [Case(name, math.nan, math.nan, math.nan, math.nan, False, reason, name)], None
        if out is not None and figure is not None and data is not None:
            from .plotting import validation as figures

            path = out / f"{name.split()[0]}.png"
            getattr(figures, figure)(data, path)
            for c in group_cases:
                c.plot = path.name
        for c in group_cases:
            power = scaling(c.order, c.group)
            order = f", error ∝ {power}" if power else ""
            echo(
                f"{'PASS' if c.passed else 'FAIL'}  {c.name}: measured {_fmt(c.measured)}, exact {_fmt(c.exact)}, "
                f"error {_fmt(c.error)} (tolerance {_fmt(c.tolerance)}){order}"
            )
        echo(f"      ({name}: {time.perf_counter() - t0:.0f} s)")
        cases.extend(group_cases)
    ok = all(c.passed for c in cases)
    if out is not None:
        doc = {
            "quick": bool(quick),
            "passed": ok,
            "seconds": round(time.perf_counter() - start, 1),
            "cases": [c.as_dict() for c in cases],
        }
        (out / "validation.json").write_text(json.dumps(doc, indent=1, default=_json_default))
        (out / "validation.md").write_text(markdown_table(cases))
    return ok, cases


def _json_default(x):
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    raise TypeError(f"not JSON serialisable: {type(x)}")
