"""Prefect 3 flows that compose the pipeline's stages (no transform logic here).

- :mod:`flows.ingest`: scheduled ingestion (inbox -> raw store/quarantine -> index -> rebuild ->
  versioned state); served by ``motiontrans serve-ingest``, run once by ``motiontrans ingest-inbox``.
- :mod:`flows.rebuild`: the per-session stages of ``dvc.yaml`` on a Dask cluster, then
  ``dvc commit`` + ``dvc repro`` for the aggregates.

Importing this package imports no Prefect; the submodules do.
"""
