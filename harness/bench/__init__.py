"""``rtbench bench``: the reference kernels' throughput, the working tree against a baseline commit, and the gate.

The benchmark's engine is product and lives here, so an installed rtbench (a wheel, no repository) runs it;
its cases are data (:mod:`~harness.bench.catalogue`, :mod:`~harness.bench.cases`). Modules (one concept each):

* :mod:`~harness.bench.gate` — the runner behind the verb: runs pytest-benchmark on the cases, turns the raw
  measurements into figures (Mrays/s, × bound, × peer, × base) and verdicts, the targets, the tables;
* :mod:`~harness.bench.stats` — the A/B verdict: paired signed-rank test, minimum effect, bootstrap interval;
* :mod:`~harness.bench.ref` — the baseline commit (``baseline.toml``) and its ``reference_tracer`` materialised
  from git into the per-machine cache;
* :mod:`~harness.bench.history` — one JSON line per run (``bench-history.jsonl``) and the trend by CPU model;
* :mod:`~harness.bench.pytest_plugin` — the pytest plugin ``rtbench bench`` loads: the ``bench`` marker, the
  run's options (``--rtbench-*``), the ``ab`` fixture and rtbench's own ``commit_info``;
* :mod:`~harness.bench.cases` — the benchmark cases pytest-benchmark times: one per benchmark and thread
  configuration (pytest collects this file by path; it is not under ``tests/``);
* :mod:`~harness.bench.catalogue` — the benchmarks: kernel, dtype, inputs regenerated from seeds, input hash;
* :mod:`~harness.bench.kit` — ray sets, scenes, the compute yardstick and the DRAM bound;
* :mod:`~harness.bench.meshes` — the displaced icosphere meshes and their ray sets (numpy only);
* :mod:`~harness.bench.oracle` — the independent output check (extended-precision numpy, ulp bounds);
* :mod:`~harness.bench.driver` — head and base worker processes timed in interleaved rounds;
* :mod:`~harness.bench.worker` — one worker process: a tree's kernels (or a peer's) on request of the driver;
* :mod:`~harness.bench.cold_start` — ``rtbench bench --cold-start``: compile time on an empty numba cache;
* :mod:`~harness.bench.first_hit` — ``rtbench bench --first-hit``: time to first hit on meshes, peak RSS;
* :mod:`~harness.bench.mesh_scaling` — ``python -m harness.bench.mesh_scaling``: the big meshes against the peers;
* :mod:`~harness.bench.suite_speed` — ``python -m harness.bench.suite_speed``: ``rtbench compare`` cold and warm;
* ``baseline.toml`` — the baseline commit's ``ref``; ``pytest.ini`` — the whole pytest configuration of the
  benchmark run (both package data: they ship in the wheel).

An installed rtbench (a wheel, no repository) runs ``rtbench bench --no-base`` from any directory: the cases,
the plugin and their configuration are all here. A base commit needs git history, so only a checkout of rtbench
can be gated against one (:func:`harness.bench.ref.is_checkout`).

This ``__init__`` imports nothing: a base worker imports :mod:`~harness.bench.worker` with the baseline's
``reference_tracer`` first on ``sys.path``, and nothing may import the head's kernels before it.
"""
