"""CLI sub-commands, one module each.

A command module defines ``register(subparsers)``, which adds its parser and sets
``func=main`` on it, and ``main(args) -> int``. Heavy imports (Taichi, matplotlib) happen inside
``main`` so that ``tmill --help`` and bad-argument errors stay fast.
"""

#: Sub-command modules in the order ``tmill --help`` lists them.
COMMANDS = (
    "run", "bench", "analyze", "figures", "paper", "render", "accuracy", "sweep", "export", "xdmf",
    "schema",
)
