# Semantic strategy (the paper's "Semantic strategies"): grounding scope x schedule, with the perception
# cost per episode beside SR: segmentation calls, image-encoder and prompt-decoder passes (the cost model
# of a promptable segmenter such as SAM 3: one encoder pass per call, one decoder pass per label prompted).
table: semantic
title: "Semantic strategy (scope x schedule), gen-r2r Val-Unseen"
base: bases/sparsenav.yaml
splits:
  - {benchmark: gen-r2r, split: val_unseen, metrics: [sr, spl, ne, osr, segmentation_calls, encoder_passes, decoder_passes]}
default: instruction + on-demand
paper_source: "SparseNav paper, semantic strategy table, R2R-CE Val-Unseen, GPT-5 VLM"
rows:
  - name: none
    set: {semantic_scope: none}
    paper: {sr: 0.346}
    note: "no grounding and no landmark memory: under language-rules the maker knows a landmark only while the last 3 frames (E_t) show it, by the frame-recognition stand-in (bearing and apparent size, no position); every row has that recognition (a VLM sees E_t in every row), so this row against the instruction rows measures the metric landmark memory (docs/ablations.md, Frame recognition)"
  - {name: dense + continuous, set: {semantic_scope: dense, schedule: continuous}, paper: {sr: 0.367}}
  - {name: dense + on-demand, set: {semantic_scope: dense, schedule: on-demand}, paper: {sr: 0.388}}
  - {name: instruction + continuous, set: {semantic_scope: instruction, schedule: continuous}, paper: {sr: 0.402}}
  - {name: instruction + on-demand, set: {}, paper: {sr: 0.428}}
notes:
  - "seg. calls, img-enc. passes, prompt-dec. passes: per episode, the cost model of a promptable segmenter such as SAM 3 (one image-encoder pass per call, one prompt-decoder pass per label prompted: 35 labels per dense call, about 2 per instruction call); counts of work, not seconds (docs/perception.md, Perception cost)"
