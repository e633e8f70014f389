# Instruction handling and memory on the RxR-like split (the paper's table "instruction & memory"):
# each row adds one component to the previous one; the last is the default.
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
  - name: sub-instructions
    set: {instruction_mode: subinstructions, frame_memory: 3, progress_tracking: false, landmark_memory: false}
    paper: {sr: 0.332}
  - name: + progress tracking
    set: {instruction_mode: subinstructions, frame_memory: 3, progress_tracking: true, landmark_memory: false}
    paper: {sr: 0.350}
  - {name: + landmark memory, set: {}, paper: {sr: 0.407}}
