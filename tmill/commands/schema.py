"""``tmill schema``: print the JSON Schema of scene files, for editors that check TOML against it.

    tmill schema > tmill-scene.schema.json

Generated from the same key table that validates scenes (:mod:`tmill.scene.jsonschema`).
"""

from __future__ import annotations

import argparse
import sys


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "schema", help="print the JSON Schema of scene files (for TOML editors)",
        description="Print the JSON Schema (draft 2020-12) of scene files, generated from the "
        "scene key table: every table and key with its type, range, unit and default. Editors "
        "that read JSON Schema for TOML (Taplo, Even Better TOML) then complete and check "
        "scene keys. Redirect it to a file: tmill schema > tmill-scene.schema.json",
    )
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    from tmill.scene.jsonschema import schema_json

    sys.stdout.write(schema_json())
    return 0
