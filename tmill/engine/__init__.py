"""The Taichi engine: state fields, neighbour list, contact law, walls, integrators, run loop.

Nothing here initialises Taichi at import; :class:`Simulation` does, through tmill.runtime.
"""

from tmill.engine.simulation import Simulation

__all__ = ["Simulation"]
