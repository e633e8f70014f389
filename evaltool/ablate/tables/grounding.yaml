# Grounding / localization variants (the paper's "Localization variants"), with the localization error
# (memory entry centre vs the true object centre, m).
table: grounding
title: "Landmark grounding, gen-r2r Val-Unseen (with localization error)"
base: bases/sparsenav.yaml
splits:
  - {benchmark: gen-r2r, split: val_unseen, metrics: [sr, spl, ne, loc_error]}
default: segmentation mask
paper_source: "SparseNav paper, grounding table, R2R-CE Val-Unseen, GPT-5 VLM, SAM 3"
rows:
  - {name: none, set: {semantic_scope: none}, paper: {sr: 0.365}}
  - {name: VLM-only (coarse), set: {segmenter: vlm-coarse}, paper: {sr: 0.346, loc_error: 1.56}}
  - {name: annotation box, set: {segmenter: box}, paper: {sr: 0.402, loc_error: 0.51}}
  - name: segmentation mask
    set: {}
    paper: {sr: 0.428, loc_error: 0.12}
    note: "oracle masks (simulator object ids) stand in for SAM 3"
