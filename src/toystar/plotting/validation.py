"""Figures of ``toystar validate`` (:mod:`toystar.validation`): drawn from
the measured data each group returns; no physics runs here."""

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..analysis import radii_from_centre  # noqa: E402
from ..exact.polytrope import density_profile  # noqa: E402


def _save(fig, path):
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _loglog(ax, ns, errs, label, marker="o"):
    ax.loglog(ns, np.maximum(np.abs(errs), 1e-8), marker=marker, label=label)


def equilibria_figure(data, path):
    """Per dimension: the density profile at the largest N against eq. (20),
    and the L1 error against N."""
    dims = sorted(data)
    fig, axes = plt.subplots(2, len(dims), figsize=(4 * len(dims), 6.5), squeeze=False)
    for col, dim in enumerate(dims):
        d = data[dim]
        r = radii_from_centre(d["pos"], d["mass"])
        ax = axes[0, col]
        ax.scatter(r, d["rho"], s=2, alpha=0.5, label=f"SPH, N = {d['N'][-1]}")
        rr = np.linspace(0, 0.8, 200)
        ax.plot(rr, density_profile(rr, d["g"], 0.75, 0.1, 1.0), "k-", label="eq. (20)")
        ax.set_xlabel("r")
        ax.set_ylabel("rho")
        ax.set_title(f"{dim}D equilibrium, adaptive h")
        ax.legend(fontsize=8)
        ax = axes[1, col]
        _loglog(ax, d["N"], d["L1"], "L1")
        ax.set_xlabel("N")
        ax.set_ylabel("L1 density error")
    _save(fig, path)


def modes_figure(data, path):
    """Per dimension: |omega / omega_exact - 1| against N for each mode, and
    the projected amplitude q(t) of each mode at the largest N."""
    dims = sorted(data)
    fig, axes = plt.subplots(2, len(dims), figsize=(4.5 * len(dims), 7), squeeze=False)
    for col, dim in enumerate(dims):
        ax = axes[0, col]
        for (l, k), d in data[dim].items():
            _loglog(ax, d["N"], d["error"], f"l={l}, k={k}")
        ax.set_xlabel("N")
        ax.set_ylabel("|omega / omega_exact - 1|")
        ax.set_title(f"{dim}D linear modes (cubic, adaptive h)")
        ax.legend(fontsize=7, ncol=2)
        ax = axes[1, col]
        for d in data[dim].values():
            q = np.asarray(d["q"])
            ax.plot(np.asarray(d["t"]) * d["omega"] / (2 * np.pi), q / max(abs(q).max(), 1e-300), lw=0.8)
        ax.set_xlabel("t / exact period")
        ax.set_ylabel("mode amplitude (normalised)")
    _save(fig, path)


def kernels_figure(data, path):
    """Per mode: |omega / omega_exact - 1| against N for each kernel."""
    ns = data["N"]
    modes = list(next(iter(data["errors"].values())))
    fig, axes = plt.subplots(1, len(modes), figsize=(4.2 * len(modes), 3.6), squeeze=False)
    for col, mode in enumerate(modes):
        ax = axes[0, col]
        for kernel, errs in data["errors"].items():
            _loglog(ax, ns, errs[mode], kernel)
        ax.set_title(f"2D mode l={mode[0]}, k={mode[1]}")
        ax.set_xlabel("N")
        ax.set_ylabel("|omega / omega_exact - 1|")
        ax.legend(fontsize=7)
    _save(fig, path)


def sod_figure(data, path):
    """Density, velocity and pressure of the Sod tube against the exact solution."""
    from ..exact.riemann import sample
    from ..validate import SOD_GAMMA, SOD_LEFT, SOD_RIGHT, SOD_TIME

    x = np.linspace(-0.6, 0.6, 1200)
    exact = sample(x, SOD_TIME, SOD_LEFT, SOD_RIGHT, SOD_GAMMA)
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.6))
    for ax, name, sph, ex in zip(axes, ("rho", "v", "P"), (data["rho"], data["v"], data["P"]), exact, strict=True):
        ax.plot(data["x"], sph, ".", ms=2, label=f"SPH, N_left = {data['N_left']}")
        ax.plot(x, ex, "k-", lw=1, label="exact")
        ax.set_xlim(-0.6, 0.6)
        ax.set_xlabel("x")
        ax.set_ylabel(name)
    axes[0].legend(fontsize=8)
    _save(fig, path)


def collision_figure(data, path):
    """The head-on collision at t = 1 with and without viscosity."""
    fig, axes = plt.subplots(1, 2, figsize=(9, 4))
    titles = ("report physics", "viscosity + energy equation")
    for ax, key, title in zip(axes, ("bare", "viscous"), titles, strict=True):
        pos, body = data[key]
        for b, colour in ((0, "tab:blue"), (1, "tab:orange")):
            sel = body == b
            ax.scatter(pos[sel, 0], pos[sel, 1], s=1, c=colour)
        ax.set_aspect("equal")
        ax.set_title(f"{title}, t = 1")
        ax.set_xlim(-2.5, 2.5)
        ax.set_ylim(-2, 2)
    _save(fig, path)


def energy_figure(data, path):
    """Energy error of the leapfrog against dt, with the dt^2 slope."""
    fig, ax = plt.subplots(figsize=(4.5, 3.6))
    dt = np.asarray(data["dt"])
    drift = np.asarray(data["drift"])
    ax.loglog(dt, drift, "o-", label="measured")
    ax.loglog(dt, drift[0] * (dt / dt[0]) ** 2, "k--", label="dt^2")
    ax.set_xlabel("dt")
    ax.set_ylabel("max relative energy error")
    ax.legend(fontsize=8)
    _save(fig, path)
