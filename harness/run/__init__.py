"""Running cells: what compare, sweep and stability share between a scene and a finished image.

=================================  ======================================================================
module                             what
=================================  ======================================================================
``harness/run/cell.py``            the cell: :class:`CellJob` (plain data in), :class:`CellResult` (plain
                                   data out), :func:`render_cell` / :func:`render_cells` (the worker side)
``harness/run/scheduler.py``       the one scheduler: order, concurrency, dead workers, the watchdog, the
                                   workers' notices as progress events (:class:`Scheduler`)
=================================  ======================================================================

Beside this package: the executors that run the tasks (:mod:`harness.executors`: the local process pool;
:mod:`harness.executors_dask`), the render cache the verbs look cells up in first (:mod:`harness.cache`), and
:mod:`harness.notices`, the channel an engine speaks through while it renders (it imports nothing, so engines
may use it).
"""
