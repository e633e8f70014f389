# Trigger quality (the paper's "Trigger variants"), as the paper defines it: precision = triggers fired while
# an object relevant to the active sub-instruction was visible / triggers; recall = appearance events (such
# an object entering view) followed by a call while it stays in view / appearance events (docs/perception.md;
# the visibility judgement is a stand-in).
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
