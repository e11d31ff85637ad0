"""Analysis of recorded runs: force chains, statistics, maps, figures (numpy, h5py, matplotlib).

Importable without Taichi: nothing here imports it, so runs can be analysed on any machine.
Units are cgs throughout (cm, s, g, dyn, erg).
"""

from tmill.analysis.chains import CRITERIA, ForceChains, connected_components, label_chains

__all__ = ["CRITERIA", "ForceChains", "connected_components", "label_chains"]
