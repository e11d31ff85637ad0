"""The force-chain rule's parameters: one frozen :class:`ChainRule`, and :data:`PAPER_RULE`.

Plain Python (no numpy), so that the command line can show the defaults in ``--help`` without
loading the analysis; :mod:`tmill.analysis.chains` applies the rule and re-exports both names.

The paper (Buchholtz & Pöschel 1997, section 3) defines chain members by three conditions: (1)
P_i > 1000 dyn; (2) "each member particle of the chain touches at least one other member"; (3)
"for all members k of the chain having two neighbors i and j, which belong to the force chain as
well", |u_ki·u_kj| < 0.85 holds, "i.e. these three particles lie almost on a line" (u_ki the unit
vector from k to i). Two choices are left to the reader, and each is an option here:

- ``criterion``, how the printed inequality of (3) is read (:data:`CRITERIA`);
- ``linking``, which set of chain bonds the conditions pick (:data:`LINKINGS`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal, get_args

#: How condition (3) is read. ``"collinear"`` **(tmill)**: the printed |u_ki·u_kj| < a is a
#: misprint for u_ki·u_kj ≤ −a, the reading "these three particles lie almost on a line" asks
#: for (a bend of at most 31.8° at a = 0.85). ``"printed"``: the inequality as printed, which
#: accepts bent triples (31.8°–148.2° between the two bonds) and rejects straight ones.
#: ``"cross"``: a dot misprinted for a cross, |u_ki × u_kj| = |sin θ| < a; it accepts straight
#: triples (a bend of at most 58.2°) and also folded ones (θ below 58.2°: i and j touch k on one
#: side).
Criterion = Literal["collinear", "printed", "cross"]
#: Which bonds the conditions pick among the contacts of strong grains. ``"mutual"``
#: **(tmill)**: each strong grain links to its best aligned pair of strong partners (else to its
#: strongest one) and a bond is a mutual link; it satisfies the three conditions but is not the
#: largest such set (a strong grain whose partners all link elsewhere is in no chain).
#: ``"maximal"``: strong contacts become bonds one by one, strongest first, whenever both grains
#: still satisfy (3) with the bonds they have (at most two, aligned), until no strong contact can
#: be added: a maximal set of bonds under the three conditions.
Linking = Literal["mutual", "maximal"]

#: The alignment criteria, in the order the command line lists them.
CRITERIA: tuple[str, ...] = get_args(Criterion)
#: The bond-set readings, in the order the command line lists them.
LINKINGS: tuple[str, ...] = get_args(Linking)

__all__ = ["CRITERIA", "LINKINGS", "PAPER_RULE", "ChainRule", "Criterion", "Linking"]


@dataclass(frozen=True)
class ChainRule:
    """The force-chain rule (stated in :mod:`tmill.analysis.chains`).

    ``threshold``: pressure P (dyn) above which a grain is strong; ``alignment``: a in [0, 1]
    (dimensionless; 0.85 ≈ a bend of at most 31.8° for ``"collinear"``); ``criterion``: how the
    paper's condition (3) is read (:data:`Criterion`); ``linking``: which bonds are kept
    (:data:`Linking`).
    """

    threshold: float = 1000.0
    alignment: float = 0.85
    criterion: Criterion = "collinear"
    linking: Linking = "mutual"

    def __post_init__(self) -> None:
        if self.criterion not in CRITERIA:
            raise ValueError(f"criterion must be one of {CRITERIA}, got {self.criterion!r}")
        if self.linking not in LINKINGS:
            raise ValueError(f"linking must be one of {LINKINGS}, got {self.linking!r}")
        if not 0.0 <= float(self.alignment) <= 1.0:
            raise ValueError(f"alignment must be in [0, 1], got {self.alignment!r}")
        # Plain floats, so that a rule built from ints or numpy scalars compares and prints alike.
        object.__setattr__(self, "threshold", float(self.threshold))
        object.__setattr__(self, "alignment", float(self.alignment))

    def as_dict(self) -> dict[str, Any]:
        """``{"threshold", "alignment", "criterion", "linking"}``, the order summaries use."""
        return {"threshold": self.threshold, "alignment": self.alignment,
                "criterion": self.criterion, "linking": self.linking}


#: The paper's rule as tmill reads it (collinear, mutual links): every default of the analysis,
#: the figures and the CLI.
PAPER_RULE = ChainRule()
