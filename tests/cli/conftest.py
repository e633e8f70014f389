"""Fixtures of the CLI tests: the adversarial suite's six real Val-Unseen episodes (``real``) and their
files written to each test's folder (``files``)."""

from tests.adversarial.conftest import files, real  # noqa: F401  (fixtures, shared with tests/adversarial)
