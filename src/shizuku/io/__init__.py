"""Output: VTU/PVD frames, diagnostics CSV, summary JSON and HDF5 checkpoints — all written
to a temporary file first and renamed, so nothing on disk is ever half-written."""
