"""evaltool: offline evaluation and ablation toolkit for vision-language navigation.

Layers (imports only go downwards):

- ``evaltool.data``     typed records (Episode, Trajectory, results); numpy + stdlib only
- ``evaltool.metrics``  VLN-CE metrics, DTW, distance providers, aggregation; numpy + stdlib only
- ``evaltool.io``       readers and writers of episode / prediction files
- ``evaltool.scoring``  the ``score(...)`` library function behind ``evaltool score``
- ``evaltool.cli``      argument parsing only; nothing imports it
"""

__version__ = "0.1.0"
