"""A planted bug: :class:`Mutant` (what a port got wrong, the cell that must fail) and its :class:`Patch` es.

The mutants themselves live with their engine (``harness/engines/<name>/mutants.py``, its spec's hook
``mutants``); :mod:`harness.mutations.catalogue` collects them in registry order.
"""

from __future__ import annotations

from dataclasses import dataclass, field

#: The status every mutant must produce.
EXPECTED = "fail"
#: Image size factor of the mutant and clean cells (320×240 scenes → 80×60: every term still covers pixels).
DEFAULT_SIZE_SCALE = 0.25

@dataclass(frozen=True)
class Patch:
    """Replace ``old`` by ``new`` in ``file`` (a path relative to the repository root, under ``harness/``);
    ``old`` must occur exactly once."""

    file: str
    old: str
    new: str

    def to_dict(self) -> dict[str, str]:
        return {"file": self.file, "old": self.old, "new": self.new}


@dataclass(frozen=True)
class Mutant:
    """One planted bug: ``kind`` says what a port got wrong, ``engine`` is the renderer whose cell must fail on
    ``scenes/<scene>.toml``."""

    name: str
    kind: str
    engine: str
    scene: str
    patches: tuple[Patch, ...]
    quick: bool = False
    size_scale: float = DEFAULT_SIZE_SCALE
    clean_statuses: tuple[str, ...] = ("pass",)
    known_hole: str = ""
    expected: str = field(default=EXPECTED, init=False)

    @property
    def cell(self) -> tuple[str, str, float]:
        """(scene, engine, size scale): the cell this mutant is judged on (and the clean tree first)."""
        return (self.scene, self.engine, self.size_scale)

    def to_dict(self) -> dict[str, object]:
        return {"name": self.name, "kind": self.kind, "engine": self.engine, "scene": self.scene,
                "size_scale": self.size_scale, "expected": self.expected, "quick": self.quick,
                "clean_statuses": list(self.clean_statuses), "known_hole": self.known_hole,
                "patches": [p.to_dict() for p in self.patches]}
