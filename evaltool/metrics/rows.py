"""The perception metrics a run records in its per-episode rows (the row's ``perception`` block; its
counts come from :mod:`evaltool.metrics.perception`), registered in ``METRICS`` beside the scorer's.

They have no ``fn``: a table reads them from the rows (the row's key, else its ``stats`` or
``perception`` entry). Trigger precision / recall and the localization error aggregate as ratios of
per-episode sums (the paper's definition, docs/perception.md); the perception cost is a mean per
episode, 0 in a row that ran without semantics (no ``perception`` block).
"""

from __future__ import annotations

from evaltool.metrics.perception import RATIOS
from evaltool.metrics.registry import METRICS, MetricSpec

_TRIGGER = {"trigger_precision": "trig. P", "trigger_recall": "trig. R"}
_COST = {"segmentation_calls": ("seg. calls", "calls", "segmentation calls per episode"),
         "encoder_passes": ("img-enc. passes", "passes", "image-encoder passes per episode (the cost model)"),
         "decoder_passes": ("prompt-dec. passes", "passes", "prompt-decoder passes per episode (the cost model)")}

for _name, _num, _den in RATIOS:
    if _name in _TRIGGER:
        METRICS.add(_name, MetricSpec(_name, None, "fraction", True, aggregation="ratio", ratio=(_num, _den),
                                      label=_TRIGGER[_name], description=f"{_name.replace('_', ' ')}: sum({_num}) / sum({_den})"))


def _localization_error_sum(block: dict) -> float:
    return block["localization_error_mean"] * block["matched_entries"]


METRICS.add("loc_error", MetricSpec("loc_error", None, "m", False, aggregation="ratio",
                                    ratio=(_localization_error_sum, "matched_entries"), label="loc. err",
                                    description="landmark localization error over matched memory entries"))
for _name, (_label, _unit, _text) in _COST.items():
    METRICS.add(_name, MetricSpec(_name, None, _unit, False, absent=0.0, label=_label, description=_text))
