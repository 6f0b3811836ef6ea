"""Scene files: which files are scenes and which reader reads each (:data:`READERS`, the one table), reading one
(:func:`load_scene`) and finding them in the directories a command names (:func:`collect_scene_files`).

A file is a scene by its suffix alone. A reader turns the file's text into a validated
:class:`~harness.scene.model.Scene`, ``reader(text, label, default_name=, source=)`` (``label`` names the file
in every error, ``default_name`` is the file's stem, ``source`` its path: mesh files are relative to it), and
raises only :class:`~harness.scene.errors.SceneError`. A new format is a reader module beside
:mod:`~harness.scene.toml_format` and one line in :data:`READERS`: :func:`load_scene` then reads it and every
scene directory collects it. A directory's ``rtbench.toml`` is never a scene: it is the project file that
declares command engines (:data:`harness.engines.PROJECT_FILE`).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from pathlib import Path

from harness.scene.errors import FieldError, SceneError
from harness.scene.model import Scene
from harness.scene.nff_format import parse_nff
from harness.scene.toml_format import parse_scene

#: A scene format's reader: ``reader(text, label, default_name=, source=) -> Scene`` (module doc).
Reader = Callable[..., Scene]

#: Scene file suffix (lower case) → its reader.
READERS: dict[str, Reader] = {
    ".toml": parse_scene,
    ".nff": parse_nff,
}
#: The file patterns a scene directory is searched for (not recursive).
SCENE_PATTERNS: tuple[str, ...] = tuple(f"*{suffix}" for suffix in READERS)


def load_scene(path: str | Path) -> Scene:
    """Read and validate one scene file with the reader of its suffix. Raises :class:`SceneError` listing every
    problem found (an unknown suffix: the file and the suffixes expected)."""
    path = Path(path)
    label = str(path)
    reader = READERS.get(path.suffix.lower())
    if reader is None:
        raise SceneError([FieldError(label, "", f"not a scene file: expected a name ending in "
                                                f"{' or '.join(READERS)}, got {path.suffix or 'no suffix'!r}")])
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SceneError([FieldError(label, "", "file not found")]) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise SceneError([FieldError(label, "", f"cannot read the file: {exc}")]) from None
    return reader(text, label, default_name=path.stem, source=path)


def scene_files_in(directory: Path) -> list[Path]:
    """The scene files of one directory: its files matching :data:`SCENE_PATTERNS`, sorted, not recursive, not the
    project file."""
    from harness.engines import PROJECT_FILE

    found = {f for pattern in SCENE_PATTERNS for f in directory.glob(pattern)}
    return sorted(f for f in found if f.is_file() and f.name != PROJECT_FILE)


def collect_scene_files(paths: Iterable[str | Path]) -> list[Path]:
    """Scene files named directly or found in named directories (:func:`scene_files_in`)."""
    out: list[Path] = []
    for p in map(Path, paths):
        if p.is_dir():
            out.extend(scene_files_in(p))
        else:
            out.append(p)
    return out
