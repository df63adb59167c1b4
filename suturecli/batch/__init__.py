"""Batch runs and parameter sweeps on a local pool or a Dask cluster."""
