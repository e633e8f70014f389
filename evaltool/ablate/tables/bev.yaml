# BEV representation given to the decision maker (the paper's "Egocentric transform").
table: bev
title: "BEV representation, gen-r2r Val-Unseen"
base: bases/sparsenav.yaml
splits:
  - {benchmark: gen-r2r, split: val_unseen, metrics: [sr, spl, ne, osr]}
default: agent-centred heading-up
paper_source: "SparseNav paper, BEV table, R2R-CE Val-Unseen, GPT-5 VLM"
rows:
  - {name: global north-up, set: {bev_view: global_north_up}, paper: {sr: 0.303}}
  - {name: agent-centred north-up, set: {bev_view: agent_north_up}, paper: {sr: 0.362}}
  - {name: agent-centred heading-up, set: {}, paper: {sr: 0.428}}
