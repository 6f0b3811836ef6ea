"""rtbench scenes — where the canonical scenes are, and which they are.

The canonical scenes ship with rtbench: in a source checkout they are its scenes/ folder, in an installed wheel
the package data rtbench_scenes (harness.locations). `rtbench compare`, `sweep` and `selftest` use them when
given no scene, and compare and sweep take one by name as well as by path (`rtbench compare hard-shadows`).

    rtbench scenes                    # the folder, then one line per scene: name, file, size, description
    rtbench scenes --path             # the folder alone, for scripts: "$(rtbench scenes --path)/glass-sphere.toml"
    rtbench scenes --json             # {"dir", "scenes": [{name, file, path, width, height, description}]}

Exit codes: 0; 1 a canonical scene file does not load (listed with its error); 2 the scenes are not installed.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--path", action="store_true", help="print only the folder of the canonical scenes")
    parser.add_argument("--json", action="store_true", help="print machine-readable JSON")


def listing(folder: Path) -> list[dict[str, Any]]:
    """One entry per scene file of ``folder`` (the files ``rtbench compare FOLDER`` would run, in its order):
    name, file (relative to the folder), path, width, height, description; ``error`` instead when it cannot be
    read. A TOML scene's tables are read, not validated (its meshes are not loaded: the first costs ≈2.5 s of
    importing trimesh; `rtbench validate` checks the files); another format is loaded."""
    from harness.scene import collect_scene_files

    out: list[dict[str, Any]] = []
    for f in collect_scene_files([folder]):
        entry: dict[str, Any] = {"name": f.stem, "file": f.relative_to(folder).as_posix(), "path": str(f)}
        try:
            entry.update(_summary(f))
        except ValueError as exc:
            entry["error"] = str(exc)
        out.append(entry)
    return out


def _summary(path: Path) -> dict[str, Any]:
    """name, width, height, description of one scene file; ValueError saying what is wrong."""
    if path.suffix != ".toml":
        from harness.scene import SceneError, load_scene

        try:
            scene = load_scene(path)
        except SceneError as exc:
            raise ValueError("; ".join(f"{e.field}: {e.message}" if e.field else e.message
                                       for e in exc.errors)) from None
        return {"name": scene.name, "width": scene.camera.width, "height": scene.camera.height,
                "description": scene.description}
    import tomllib

    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise ValueError(f"cannot read the file: {exc}") from None
    scene = data.get("scene") if isinstance(data.get("scene"), dict) else {}
    camera = data.get("camera") if isinstance(data.get("camera"), dict) else {}
    return {"name": str(scene.get("name") or path.stem), "width": camera.get("width"),
            "height": camera.get("height"), "description": str(scene.get("description") or "")}


#: Longest description printed in the listing (the JSON has it whole).
DESCRIPTION_CHARS = 90


def run(args: argparse.Namespace) -> int:
    from harness.locations import canonical_scenes_dir

    try:
        folder = canonical_scenes_dir()
    except FileNotFoundError as exc:
        print(f"rtbench scenes: {exc}", file=sys.stderr)
        return 2
    if args.path:
        print(folder)
        return 0
    entries = listing(folder)
    if args.json:
        print(json.dumps({"dir": str(folder), "scenes": entries}, indent=1, ensure_ascii=False))
    else:
        print(f"canonical scenes: {folder} ({len(entries)})")
        wide_name = max((len(e["name"]) for e in entries), default=4)
        wide_file = max((len(e["file"]) for e in entries), default=4)
        for e in entries:
            text = e.get("description", "")
            text = text if len(text) <= DESCRIPTION_CHARS else text[:DESCRIPTION_CHARS - 1].rstrip() + "…"
            size = f"{e['width']}×{e['height']}" if isinstance(e.get("width"), int) and isinstance(
                e.get("height"), int) else "?"
            about = f"error: {e['error']}" if "error" in e else f"{size}  {text}"
            print(f"  {e['name']:<{wide_name}}  {e['file']:<{wide_file}}  {about}".rstrip())
    return 1 if any("error" in e for e in entries) else 0
