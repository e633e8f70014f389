"""The ablation suite: the paper's tables (``evaltool/ablate/tables/*.yaml``, package data), a resumable parallel runner, its executors."""
