"""Reproductions of published results: they run simulations (:mod:`tmill.runner`) and analyse
them (:mod:`tmill.analysis`), so they sit above both. ``paper``: Buchholtz & Pöschel (1997),
``tmill paper``.
"""
