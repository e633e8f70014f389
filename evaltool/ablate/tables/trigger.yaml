# Trigger quality (METHOD.md "Trigger variants"): precision = correct triggers / triggers, recall =
# correct triggers / steps where a correct trigger was possible (visibility truth is a stand-in).
table: trigger
title: "Grounding trigger quality, gen-r2r Val-Unseen"
base: bases/sparsenav.yaml
splits:
  - {benchmark: gen-r2r, split: val_unseen, metrics: [sr, spl, trigger_precision, trigger_recall]}
default: sub-instruction-aware
paper_source: "SparseNav paper, trigger table (precision / recall), R2R-CE Val-Unseen"
rows:
  - {name: periodic, set: {schedule: periodic}, paper: {trigger_precision: 0.415, trigger_recall: 0.456}}
  - {name: visibility only, set: {schedule: on-demand, trigger: visibility}, paper: {trigger_precision: 0.721, trigger_recall: 0.998}}
  - {name: sub-instruction-aware, set: {}, paper: {trigger_precision: 0.904, trigger_recall: 0.998}}
