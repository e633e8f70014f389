# Stand-in table, runnable before the semantic components and language-rules exist: the waypoint
# sets with the privileged oracle decision maker (knows the geodesic distance to the goal) and no
# semantics. An upper bound of the geometry with a perfect chooser, not an agent result; the paper's
# values (a VLM) stand beside it only for orientation.
table: waypoints_oracle
title: "Waypoint candidate sets with oracle decisions (stand-in), gen-r2r Val-Unseen"
base: {policy: sparsenav, policy_config: {decision_maker: oracle, semantic_scope: none, depth_stride: 2}}
splits:
  - {benchmark: gen-r2r, split: val_unseen, metrics: [sr, spl, ne, osr, ndtw]}
default: frontier+front+sides
paper_source: "SparseNav paper, waypoint table, R2R-CE Val-Unseen, GPT-5 VLM (not oracle decisions)"
rows:
  - {name: local, set: {candidate_set: local}, paper: {sr: 0.291}}
  - {name: frontier, set: {candidate_set: frontier}, paper: {sr: 0.352}}
  - {name: frontier+front, set: {candidate_set: frontier+front}, paper: {sr: 0.374}}
  - {name: frontier+front+sides, set: {candidate_set: frontier+front+sides}, paper: {sr: 0.428}}
