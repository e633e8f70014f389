"""The ablation suite: tables from ``ablations/*.yaml``, a resumable parallel runner, its executors."""
