"""Exact results and the simulated test cases that are checked against them.

Used by the test suite (fixed tolerances) and by ``tmill accuracy`` (sweeps of dt and scheme).
"""
