"""Evaluation tests build a tiny random checkpoint with the dataset tests' factories."""

from __future__ import annotations

from tests.dataset.conftest import make_prepared, make_session, make_shards  # noqa: F401 (fixtures)
