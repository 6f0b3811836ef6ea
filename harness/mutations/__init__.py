"""Mutation testing of the harness itself: planted engine-port bugs that the verdicts must catch.

A *mutant* is a bug of a kind a real engine port gets wrong (a light off by a factor, the camera's fov treated
as horizontal, kt instead of kt² in a shadow, …), written as exact-text patches to a copy of ``harness/``. The
copy is what every process of a run imports — the ``rtbench compare`` CLI, its spawned cell workers and the
persistent Mitsuba subprocess — because cells do not run in the process that would patch them in memory.
A mutant is *caught* when its cell's status is ``fail``; ``pass``, ``warn`` and ``expected-deviation`` are
escapes. ``rtbench selftest`` runs the clean copy on the same cells first (they must pass), then every mutant,
and prints the mutation score (caught / planted), which the report shows.

Modules, one concept each:

* :mod:`harness.mutations.mutant` — a mutant (name, kind of bug, engine, scene, patches) and its patches;
* :mod:`harness.mutations.catalogue` — every engine's mutants (``harness/engines/<name>/mutants.py``) collected,
  the quick subset;
* :mod:`harness.mutations.tree` — the patched copies of ``harness/`` in a stable cache directory;
* :mod:`harness.mutations.runner` — runs the clean and the mutant cells through the real CLI and builds
  ``selftest.json`` (the score and the table).
"""
