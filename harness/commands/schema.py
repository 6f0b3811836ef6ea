"""rtbench schema — print a published JSON Schema (draft 2020-12).

``rtbench schema scene`` prints the schema of the JSON input a command engine declared with ``input = "json"``
reads (the validated scene, every default filled in, with ``"schema": "rtbench.scene"`` and a ``version``
field): a tracer in any language can validate its input against it. docs/TEAM.md ("Command engines") describes
the protocol.
"""

from __future__ import annotations

import argparse
import json

#: schema name → what it describes
SCHEMAS = {"scene": "the JSON scene input of a command engine (input = \"json\")"}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("name", choices=tuple(SCHEMAS), help="; ".join(f"{k}: {v}" for k, v in SCHEMAS.items()))


def run(args: argparse.Namespace) -> int:
    from harness import engines

    print(json.dumps(engines.scene_schema(), indent=2, ensure_ascii=False))
    return 0
