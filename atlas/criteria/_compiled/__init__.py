"""The compiled pieces of the built-in criteria's simulator kernels, one module per criterion.

Each module defines its criterion's compiled state (a namedtuple of arrays and scalars), the
protocol functions of ``atlas.criteria.kernels`` (trial, start_end, commit and, where the
criterion keeps a crack-speed estimate, advance, on_failure and restore) and registers them
(``register_compiled``). They are the NumPy kernel states' rules (in the criteria's own
modules), operation for operation: both engines place failures at the same times.

The modules import numba; the criteria import them where they build a compiled state.
"""
