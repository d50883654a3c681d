"""SPH schemes: the physics of the density and force loops, one module each.

A scheme module holds, marked with :func:`toystar.sph.build.interaction`,
the functions the traversals of :mod:`toystar.sph.traversal` call (SWIFT's
``hydro_iact.h`` and ``hydro.h`` in one file):

density loop, on the scheme's tuple of arrays ``D``:
    ``density_start(i, D) -> ci``       what the pair terms need of particle i
    ``density_zero() -> s``             i's accumulators (a tuple of floats)
    ``density_gather(s, ci, j, m_j, dx, dy, dz, r, f_i, df_i, D) -> s``
                                        j's term of i's sums (one-sided)
    ``density_both(s, ci, i, j, m_i, m_j, dx, dy, dz, r, f_i, df_i, f_j, df_j, D) -> s``
                                        both terms of a pair: i's returned,
                                        j's added to D
    ``density_clear(i, D)``, ``density_add(i, s, D)``, ``density_finish(i, h_i, D)``
                                        zero, accumulate and finish i's fields
force loop, on the tuple ``F``:
    ``force_start``, ``force_zero``, ``force_clear``, ``force_add``, ``force_finish``
                                        as above
    ``force_gather(s, ci, j, m_j, dx, dy, dz, r, inv_r, F_i, F_j, F) -> (g, s)``
    ``force_both(s, ci, i, j, m_i, m_j, dx, dy, dz, r, inv_r, F_i, F_j, F) -> (g, s)``
                                        g: the symmetric coefficient of the
                                        central pair acceleration (the
                                        traversal applies it to both particles)

and, unmarked, the Python driver ``accelerate(t, p, work, cfg)`` that runs
the loops of one force evaluation through a
:class:`toystar.sph.build.Traversal` ``t``, and ``work_arrays(n, dim)`` giving the
scheme's scratch arrays. Tests loop over :data:`SCHEMES`.
"""

from . import report, standard

SCHEMES = {
    "report": report,
    "standard": standard,
}
