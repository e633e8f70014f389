# Waypoint candidate sets (the paper's "Candidates").
table: waypoints
title: "Waypoint candidate sets, gen-r2r Val-Unseen"
base: bases/sparsenav.yaml
splits:
  - {benchmark: gen-r2r, split: val_unseen, metrics: [sr, spl, ne, osr]}
default: frontier+front+sides
paper_source: "SparseNav paper, waypoint table, R2R-CE Val-Unseen, GPT-5 VLM"
rows:
  - {name: local, set: {candidate_set: local}, paper: {sr: 0.291}}
  - {name: frontier, set: {candidate_set: frontier}, paper: {sr: 0.352}}
  - {name: frontier+front, set: {candidate_set: frontier+front}, paper: {sr: 0.374}}
  - {name: frontier+front+sides, set: {}, paper: {sr: 0.428}}
