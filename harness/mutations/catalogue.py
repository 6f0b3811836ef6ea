"""The catalogue of planted bugs (mutants) that ``rtbench selftest`` and ``tests/mutations/`` run.

Each :class:`Mutant` is one bug of a kind a real engine port gets wrong, as exact-text patches to files of
``harness/`` (converters, adapters, the Mitsuba integrator), written beside the engine they break
(``harness/engines/<name>/mutants.py``) and collected here in registry order, run on the smallest canonical
scene that exercises the term it breaks, at a reduced size. Every mutant must make its cell ``fail``: never
``pass``, ``warn`` or ``expected-deviation``. :data:`QUICK` is the subset CI runs (< 3 minutes with its clean
cells on 2 cores).

``clean_statuses`` is what the *unpatched* copy must give on the same cell (``pass`` unless the scene declares a
deviation the engine really has, e.g. POV-Ray's fade on the attenuation scene: ``expected-deviation``).
``known_hole`` names a verdict rule that is not in this tree yet and lets the mutant escape: the mutant stays in
the score (an escape counts against it) and the report and the tests say why.

How a new engine gets mutants (docs/TEAM.md has the checklist): for each lecture term its adapter or converter
maps, add a :class:`Mutant` that breaks that mapping the way a port would (a factor, an off-by-one, a missing
compensation, an axis, a forgotten condition), on a scene of ``scenes/`` that exercises the term; run
``rtbench selftest --mutant NAME``; if the mutant escapes, the harness is blind to that bug: fix the verdict,
not the mutant.
"""

from __future__ import annotations

from harness import engines
from harness.mutations.mutant import DEFAULT_SIZE_SCALE, EXPECTED, Mutant, Patch

__all__ = ["DEFAULT_SIZE_SCALE", "EXPECTED", "MUTANTS", "QUICK", "Mutant", "Patch", "by_name", "select"]


def _collect() -> tuple[Mutant, ...]:
    """Every engine's mutants (its spec's hook ``mutants``: ``harness/engines/<name>/mutants.py``), in registry
    order."""
    out: list[Mutant] = []
    for name in engines.names():
        out.extend(engines.hook(name, "mutants") or ())
    return tuple(out)


MUTANTS: tuple[Mutant, ...] = _collect()

#: The quick subset (CI): both engines; POV-Ray's converter, Mitsuba's converter, adapter and integrator.
QUICK: tuple[str, ...] = tuple(m.name for m in MUTANTS if m.quick)


def by_name(name: str) -> Mutant:
    """The mutant called ``name``; ``KeyError`` naming the known mutants otherwise."""
    for m in MUTANTS:
        if m.name == name:
            return m
    raise KeyError(f"unknown mutant {name!r}; expected one of: {', '.join(m.name for m in MUTANTS)}")


def select(names: list[str] | None = None, quick: bool = False) -> list[Mutant]:
    """The mutants to run: ``names`` (in catalogue order), else the quick subset, else all of them."""
    if names:
        wanted = {by_name(n).name for n in names}
        return [m for m in MUTANTS if m.name in wanted]
    return [m for m in MUTANTS if m.quick] if quick else list(MUTANTS)
