"""Running cells: what compare, sweep and stability share between a scene and a finished image.

=============================  ==========================================================================
module                         what
=============================  ==========================================================================
``harness/run/cell.py``        the cell: :class:`CellJob` (plain data in), :class:`CellResult` (plain data
                               out), :func:`render_cell` (the worker function)
=============================  ==========================================================================

The executors that run cells (:mod:`harness.executors`: the local process pool, :mod:`harness.executors_dask`)
and the render cache (:mod:`harness.cache`) stay beside this package.
"""
