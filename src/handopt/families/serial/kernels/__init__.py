"""Numba kernels (compiled with ``cache=True`` through :mod:`handopt.jit`); their public
wrappers are the modules of the package above."""
