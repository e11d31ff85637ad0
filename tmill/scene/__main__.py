"""``python -m tmill.scene > docs/scenes.md``: the scene reference from the key table."""

import sys

from tmill.scene.keys import schema_markdown

sys.stdout.write(schema_markdown())
