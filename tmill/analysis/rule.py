"""The force-chain rule's parameters: one frozen :class:`ChainRule`, and :data:`PAPER_RULE`.

Plain Python (no numpy), so that the command line can show the defaults in ``--help`` without
loading the analysis; :mod:`tmill.analysis.chains` applies the rule and re-exports both names.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

#: The alignment criteria (see :mod:`tmill.analysis.chains`).
CRITERIA = ("collinear", "printed")

__all__ = ["CRITERIA", "PAPER_RULE", "ChainRule"]


@dataclass(frozen=True)
class ChainRule:
    """The three numbers of the force-chain rule (stated in :mod:`tmill.analysis.chains`).

    ``threshold``: pressure P (dyn) above which a grain is strong; ``alignment``: a in [0, 1]
    (dimensionless; 0.85 ≈ a bend of at most 31.8° for ``"collinear"``); ``criterion``:
    ``"collinear"`` or ``"printed"``.
    """

    threshold: float = 1000.0
    alignment: float = 0.85
    criterion: str = "collinear"

    def __post_init__(self) -> None:
        if self.criterion not in CRITERIA:
            raise ValueError(f"criterion must be one of {CRITERIA}, got {self.criterion!r}")
        if not 0.0 <= float(self.alignment) <= 1.0:
            raise ValueError(f"alignment must be in [0, 1], got {self.alignment!r}")
        # Plain floats, so that a rule built from ints or numpy scalars compares and prints alike.
        object.__setattr__(self, "threshold", float(self.threshold))
        object.__setattr__(self, "alignment", float(self.alignment))

    def as_dict(self) -> dict[str, Any]:
        """``{"threshold", "alignment", "criterion"}``, the order summaries and files use."""
        return {"threshold": self.threshold, "alignment": self.alignment,
                "criterion": self.criterion}


#: The paper's rule, read as collinear: every default of the analysis, the figures and the CLI.
PAPER_RULE = ChainRule()
