from __future__ import annotations

import pytest

from tests.runs.bench import build_tiny


@pytest.fixture(scope="session")
def tiny_bench(tmp_path_factory):
    """(manifest dir, datasets root, SplitBuild) of a 4-episode generated benchmark."""
    return build_tiny(tmp_path_factory.mktemp("tiny-bench-perception"))
