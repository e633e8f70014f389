# Instruction handling and memory on the RxR-like split (the paper's table "instruction & memory"):
# each row adds one component to the previous one; "+ landmark memory" is the default. The last row is
# the default with the paper's landmark query Q_i = Landmark(s_i) (the active sub-instruction's labels
# only) instead of ours, which also asks for the next landmark-bearing sub-goal's labels: the two
# definitions on the same episodes.
table: instruction_memory
title: "Instruction & memory, gen-rxr Val-Unseen"
base: bases/sparsenav.yaml
splits:
  - {benchmark: gen-rxr, split: val_unseen, metrics: [sr, spl, ne, ndtw]}
default: + landmark memory
paper_source: "SparseNav paper, instruction & memory table, RxR-CE Val-Unseen, GPT-5 VLM"
rows:
  - name: full instruction
    set: {instruction_mode: full, frame_memory: 0, progress_tracking: false, landmark_memory: false}
    paper: {sr: 0.298}
  - name: + temporal memory
    set: {instruction_mode: full, frame_memory: 3, progress_tracking: false, landmark_memory: false}
    paper: {sr: 0.315}
    note: "E_t of 3 frames against none: under language-rules the frames reach the maker through the frame-recognition stand-in (which landmarks the frames show, at what bearing and apparent size; docs/ablations.md, Frame recognition)"
  - name: sub-instructions
    set: {instruction_mode: subinstructions, frame_memory: 3, progress_tracking: false, landmark_memory: false}
    paper: {sr: 0.332}
  - name: + progress tracking
    set: {instruction_mode: subinstructions, frame_memory: 3, progress_tracking: true, landmark_memory: false}
    paper: {sr: 0.350}
  - {name: + landmark memory, set: {}, paper: {sr: 0.407}}
  - name: "+ landmark memory, paper query (no look-ahead)"
    set: {instruction_manager_config: {lookahead: false}}
    note: "the paper's query: the active sub-instruction's landmark labels only; the default row also asks for the next landmark-bearing sub-goal's (instruction_manager_config.lookahead, docs/perception.md)"
