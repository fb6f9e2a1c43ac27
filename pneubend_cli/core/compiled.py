"""numba's compiler for every kernel of the package, its on-disk cache keyed to the kernels' source.

Kernel modules import `njit` (and `prange`) from here, never from numba directly, so that the cache
directory is chosen (`compiled_cache.use_keyed_cache`) before the first kernel is decorated, and only
once something needs numba.
"""

from numba import njit, prange

from pneubend_cli.core.compiled_cache import announce_compilation, use_keyed_cache

announce_compilation(use_keyed_cache())

__all__ = ["njit", "prange"]
