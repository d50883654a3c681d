"""Kernel registry.

Every kernel is written W(r, h) = sigma_d / h^d f(q) with q = r / h. Each
kernel module provides compiled ``sigma(dim)``, ``f(q)`` and ``df(q)`` (so the
loops compute sigma_d / h^d once per particle, not once per pair) and
vectorised numpy twins ``w_numpy`` / ``dwdr_numpy`` of W and dW/dr (used by
the all-pairs oracle and the tests). :func:`toystar.sph.build.build`
compiles the traversals once per kernel with its module's ``f`` and ``df``
inlined. A new kernel is added by writing its module and registering it in
:data:`KERNELS`; the tests loop over :data:`KERNELS`.
"""

from dataclasses import dataclass
from types import ModuleType

from . import cubic, gaussian, quintic, wendland


@dataclass(frozen=True)
class Kernel:
    """A registered kernel.

    Attributes
    ----------
    name : registry key used in run files.
    support : support radius in units of h (``None``: infinite support).
    module : module with compiled ``sigma``, ``f``, ``df`` and numpy ``w_numpy``, ``dwdr_numpy``.
    swift_gamma : support radius / SWIFT's h per dimension (for snapshots).
    eta : default h / (m / rho)^(1/d) of ``smoothing_length = "adaptive"``.
    sound_limit : C of the largest stable fixed step dt < C h / c by
        dimension 1, 2, 3 (the run's stability check blames dt past it;
        see below).
    """

    name: str
    support: float | None
    module: ModuleType
    swift_gamma: tuple
    eta: float = 1.2
    sound_limit: tuple = (0.6, 1.0, 1.0)

    def w_numpy(self, r, h, dim):
        return self.module.w_numpy(r, h, dim)

    def dwdr_numpy(self, r, h, dim):
        return self.module.dwdr_numpy(r, h, dim)


# Default eta (adaptive h): 1.2 for the cubic spline and the Gaussian (about
# 18 neighbours in 2D, 58 in 3D; Price 2012, sec. 3.2), 1.0 for the quintic
# (support 3h: 28 and 113), and for the Wendland kernels growing with their
# order, as Dehnen & Aly (2012, sec. 5) find they need more neighbours to
# resolve what they can: 1.4, 1.45, 1.6 (25, 26, 32 neighbours in 2D).
# Wendland C2's is the smallest eta at which the relaxed star's 2D bar mode
# is as good as the other Wendland kernels' (measured at N = 6400, four
# random starts: +2.3 to +2.5% fast at eta 1.3, the cubic's h / spacing in
# Dehnen & Aly's units, +1.6 to +1.8% at 1.35, +0.6 to +0.9% at 1.4, +0.4%
# at 1.5; C4 at 1.45 +1.0%; docs/validation.md).
#
# The sound limit, C in dt < C h / c, c the largest sound speed at the start
# (`python benchmarks/sound_limit.py [--dim D]`; benchmarks/RESULTS.md,
# sessions 34 and 35): the undamped report star (N = 1000 in 2D and 3D, 200
# to 1600 in 1D; fixed h = 0.04 eta / 1.2 in 2D, the same in particle spacings
# elsewhere; to t = 16). In 2D it keeps its energy to 1.1% up to 0.8 h / c
# with the cubic spline (+6.8% at 0.9, +270% at 1.0), to 0.9% up to 1.0 with
# the Gaussian and the quintic (+160%, +210% at 1.2). The Wendland kernels,
# with their larger eta, go unstable sooner in units of their h: C2 0.4% at
# 0.7, 5% at 0.8, +68% at 0.9; C4 0.5% at 0.6, 3.5% at 0.7, +250% at 0.8; C6
# 0.5% at 0.5, 1.7% at 0.6, +110% at 0.7. In 3D each holds 0.1 further (the
# cubic +14% at 1.0, the Gaussian and the quintic +14% and +5% at 1.2; C2,
# C4, C6 +3%, +7.5%, +3% at 0.9, 0.8, 0.7), so 3D keeps the 2D limits; in 1D
# each goes 0.1-0.4 sooner, and where depends on the random start, whose
# densest clump sets c (1D at N = 800 and 1600, the largest energy change of
# the two: the cubic +8.5% at 0.6, x18 at 0.7; the Gaussian +1.8% at 0.7,
# +87% at 0.8; the quintic +0.6% at 0.7, +17.5% at 0.8; C2 +7.1% at 0.6,
# +40% at 0.7; C4 +3.7% at 0.6, x49 at 0.7; C6 +1.4% at 0.5, x48 at 0.6;
# session 34's N = 200 and 400 had each 0.1 higher but C4's and C6's).
#
# SWIFT's h is the support radius H divided by gamma_K = H / (2 sigma_K),
# sigma_K^2 = <r^2> / d the kernel's second moment (Dehnen & Aly 2012, table
# 1; recomputed by quadrature in tests/test_kernels.py), by dimension 1, 2, 3.
# For the truncated Gaussian toystar uses the cubic spline's constants.
_CUBIC_GAMMA = (1.732051, 1.778002, 1.825742)

KERNELS = {
    "gaussian": Kernel("gaussian", None, gaussian, _CUBIC_GAMMA, 1.2, (0.7, 1.0, 1.0)),
    "cubic": Kernel("cubic", cubic.SUPPORT, cubic, _CUBIC_GAMMA, 1.2, (0.6, 1.0, 1.0)),
    "quintic": Kernel("quintic", quintic.SUPPORT, quintic, (2.121320, 2.158130, 2.195775), 1.0, (0.7, 1.0, 1.0)),
    "wendland_c2": Kernel(
        "wendland_c2", wendland.SUPPORT, wendland.C2, (1.620185, 1.897367, 1.936492), 1.4, (0.6, 0.8, 0.8)
    ),
    "wendland_c4": Kernel(
        "wendland_c4", wendland.SUPPORT, wendland.C4, (1.936492, 2.171241, 2.207940), 1.45, (0.6, 0.7, 0.7)
    ),
    "wendland_c6": Kernel(
        "wendland_c6", wendland.SUPPORT, wendland.C6, (2.207940, 2.415229, 2.449490), 1.6, (0.5, 0.6, 0.6)
    ),
}


def get_kernel(name: str) -> Kernel:
    """Return the registered kernel ``name`` or raise ``KeyError``."""
    return KERNELS[name]
