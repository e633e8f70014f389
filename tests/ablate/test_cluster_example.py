"""deploy/ray-cluster.yaml, the cluster launcher example: a config `ray up` accepts (Ray's own schema
and checks), one CPU per unit, every node set up with evaltool and the same built benchmarks."""

from __future__ import annotations

import pytest
import yaml

from tests.ablate.ray_cluster import ROOT

EXAMPLE = ROOT / "deploy" / "ray-cluster.yaml"


def test_ray_up_accepts_the_example():
    pytest.importorskip("ray")
    from ray.autoscaler._private.util import prepare_config, validate_config

    config = prepare_config(yaml.safe_load(EXAMPLE.read_text()))
    validate_config(config)  # what `ray up` checks before it starts a node
    assert config["provider"]["type"] == "local" and len(config["provider"]["worker_ips"]) == 3
    assert config["max_workers"] == 3


def test_the_example_starts_a_head_and_workers_that_join_it_with_the_suites_setup():
    config = yaml.safe_load(EXAMPLE.read_text())
    head = " ".join(config["head_start_ray_commands"])
    workers = " ".join(config["worker_start_ray_commands"])
    assert "ray start --head --port=6379" in head and "ray start --address=$RAY_HEAD_IP:6379" in workers
    setup = " ".join(config["setup_commands"])
    assert "pip install" in setup and "[all]" in setup and "evaltool datasets build" in setup
    assert "make ablations EXECUTOR=ray ADDRESS=127.0.0.1:6379" in EXAMPLE.read_text()
