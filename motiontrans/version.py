"""The package version, written into what the project makes (policy.json, the policy server's
hello). A module of its own rather than ``motiontrans/__init__.py``: every stage imports the package
root, but only the stages whose outputs carry the version depend on this file (their dvc.yaml deps
name it), so a version bump reruns exactly those. Kept equal to pyproject.toml's ``version``
(tests/test_layout.py checks it)."""

__version__ = "0.1.0"
