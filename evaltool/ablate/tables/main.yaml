# Main table (the paper's "Paper results"): SparseNav on both splits. The paper's values are its own
# (GPT-5 + SAM 3 on R2R-CE / RxR-CE Val-Unseen), shown beside ours, never targets.
table: main
title: "Main results, Val-Unseen (gen-r2r: SR/SPL/NE/OSR; gen-rxr: SR/SPL/NE/nDTW)"
base: bases/sparsenav.yaml
splits:
  - {benchmark: gen-r2r, split: val_unseen, metrics: [sr, spl, ne, osr]}
  - {benchmark: gen-rxr, split: val_unseen, metrics: [sr, spl, ne, ndtw]}
default: sparsenav
paper_source: "SparseNav paper, main table, R2R-CE / RxR-CE Val-Unseen, GPT-5 VLM, SAM 3"
rows:
  - name: sparsenav
    set: {}
    paper: {gen-r2r: {sr: 0.428, spl: 0.352, ne: 5.96, osr: 0.534}, gen-rxr: {sr: 0.407, spl: 0.241, ne: 7.82, ndtw: 0.486}}
  - name: sparsenav, oracle decisions
    set: {decision_maker: oracle}
    note: "stand-in: the privileged oracle chooses candidates (upper bound of the loop with perfect decisions)"
  - name: reference policy
    run: {policy: reference}
    note: "stand-in: the simulator's shortest path (the executor's upper bound, not an agent)"
