"""Run files: the HDF5 (H5MD 1.1) file a simulation writes and every analysis reads."""

from tmill.io.runfile import RunFile, RunWriter

__all__ = ["RunFile", "RunWriter"]
