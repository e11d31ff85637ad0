"""Benchmarks and studies: ``tmill bench`` (speed), ``tmill accuracy`` (speed against error)."""
