# The paper's waypoint-set ablation (Table "waypoint", R2R-CE Val-Unseen, GPT-5 as the VLM):
# reported values to stand beside ours, never targets. Row labels are our candidate-set names.
source: "SparseNav paper, waypoint table, R2R-CE Val-Unseen, GPT-5 VLM decisions"
rows:
  local: {sr: 0.291}
  frontier: {sr: 0.352}
  frontier+front: {sr: 0.374}
  frontier+front+sides: {sr: 0.428}
