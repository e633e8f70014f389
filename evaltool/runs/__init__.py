"""Closed-loop benchmark runs: ``run_benchmark(config) -> RunResult`` writes a run folder
(manifest, predictions, per-episode rows, summary, optional episode logs). See docs/runs.md."""
