"""rtbench's SPD generators against the original SPD programs' output (fixtures/, made by the programs
themselves: fixtures/README.md says which commit and command), the SPD table's primitive counts, the size
ranges, and the streaming blocks (the big sizes split the recursion; forcing tiny blocks here must change
nothing)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from harness import spd
from harness.spd import balls, rings, teapot, tetra, tree

FIXTURES = Path(__file__).parent / "fixtures"
FIXTURE_FILES = sorted(FIXTURES.glob("*.nff"))
NAME = re.compile(r"(?P<db>[a-z]+)-s(?P<size>\d+)-r1-c\.nff")


def _fixture_id(path: Path) -> str:
    return path.stem


def _assert_same_lines(ours: str, theirs: str, label: str) -> None:
    a, b = ours.splitlines(), theirs.splitlines()
    if a == b:
        return
    first = next((i for i, (x, y) in enumerate(zip(a, b, strict=False)) if x != y), min(len(a), len(b)))
    pytest.fail(f"{label}: {len(a)} lines vs SPD's {len(b)}; first difference at line {first + 1}: "
                f"ours {a[first] if first < len(a) else '<end>'!r}, SPD {b[first] if first < len(b) else '<end>'!r}")


def test_every_database_has_fixtures_at_several_sizes() -> None:
    sizes: dict[str, set[int]] = {}
    for f in FIXTURE_FILES:
        m = NAME.fullmatch(f.name)
        assert m, f"fixture {f.name} is not named DB-sSIZE-r1-c.nff"
        sizes.setdefault(m["db"], set()).add(int(m["size"]))
    assert set(sizes) == set(spd.DATABASES)
    assert all(len(s) >= 2 for s in sizes.values()), sizes


@pytest.mark.parametrize("path", FIXTURE_FILES, ids=_fixture_id)
def test_output_equals_the_spd_program_line_for_line(path: Path) -> None:
    m = NAME.fullmatch(path.name)
    assert m
    _assert_same_lines(spd.generate(m["db"], int(m["size"])), path.read_text(), path.name)


@pytest.mark.parametrize("path", FIXTURE_FILES, ids=_fixture_id)
def test_primitive_formula_counts_what_is_written(path: Path) -> None:
    m = NAME.fullmatch(path.name)
    assert m
    assert spd.database(m["db"]).primitives(int(m["size"])) == spd.count_primitives(path.read_text())


@pytest.mark.parametrize("name", list(spd.DATABASES))
def test_default_size_gives_the_spd_table_count(name: str) -> None:
    db = spd.database(name)
    text = spd.generate(name)
    assert spd.count_primitives(text) == spd.TABLE_PRIMITIVES[name] == db.primitives(db.DEFAULT_SIZE)


def test_defaults_are_the_tables_sizes() -> None:
    assert {n: m.DEFAULT_SIZE for n, m in spd.DATABASES.items()} == {
        "balls": 4, "gears": 4, "mount": 6, "rings": 7, "teapot": 12, "tetra": 6, "tree": 11}


@pytest.mark.parametrize("name", list(spd.DATABASES))
def test_sizes_outside_the_range_are_refused_with_the_range(name: str) -> None:
    db = spd.database(name)
    for bad in (db.MIN_SIZE - 1, db.MAX_SIZE + 1):
        with pytest.raises(spd.SizeError, match=rf"{db.MIN_SIZE}\.\.{db.MAX_SIZE}"):
            spd.generate(name, bad)


def test_mount_stops_where_the_original_hash_is_undefined() -> None:
    assert spd.database("mount").MAX_SIZE == 7  # shift by 7 - size bits


@pytest.mark.parametrize(("module", "constant", "value", "name", "size"), [
    (balls, "BLOCK_NODES", 7, "balls", 3),   # 820 spheres in blocks of ≤ 7 nodes: the recursion walks to leaves
    (tree, "BLOCK_NODES", 3, "tree", 6),
    (tetra, "BLOCK_LEAVES", 4, "tetra", 5),
    (teapot, "BLOCK_TRIANGLES", 40, "teapot", 3),
    (rings, "BLOCK_OBJECTS", 2, "rings", 3),
])
def test_streaming_blocks_change_nothing(monkeypatch: pytest.MonkeyPatch, module, constant: str, value: int,
                                         name: str, size: int) -> None:
    monkeypatch.setattr(module, constant, value)
    _assert_same_lines(spd.generate(name, size), (FIXTURES / f"{name}-s{size}-r1-c.nff").read_text(),
                       f"{name} {size} with {constant}={value}")


def test_write_file_is_atomic_and_complete(tmp_path: Path) -> None:
    out = tmp_path / "t.nff"
    spd.write_file("tetra", 3, out)
    assert out.read_text() == (FIXTURES / "tetra-s3-r1-c.nff").read_text()
    assert [p.name for p in tmp_path.iterdir()] == ["t.nff"]
    with pytest.raises(spd.SizeError):
        spd.write_file("tetra", 13, tmp_path / "u.nff")
    assert not (tmp_path / "u.nff").exists()
