# The SparseNav default (the paper; the shared config vocabulary): every ablation row overrides a few
# of these fields. Decisions by `language-rules` until a VLM reply cache exists; `oracle` segmentation
# (mask grounding from the simulator's object ids) is a named stand-in for SAM 3.
# depth_stride 2: the obstacle map reads every 2nd depth pixel along both axes. That is the automatic
# stride on RxR-CE's 640x480 camera and a choice for speed on R2R-CE's 256x256 one (automatic: 1),
# measured on 40 gen-r2r episodes: SR 40.0 vs 32.5 % (McNemar p = 0.55), collisions 2.3 vs 2.0 per
# episode, 2.5x less worker time (docs/ablations.md, "Depth stride"); the tables say so under them.
policy: sparsenav
policy_config:
  depth_stride: 2
  decision_maker: language-rules
  candidate_set: frontier+front+sides
  bev_view: agent_heading_up
  instruction_manager: rules
  instruction_mode: subinstructions
  progress_tracking: true
  frame_memory: 3
  landmark_memory: true
  semantic_scope: instruction
  schedule: on-demand
  trigger: subinstruction
  segmenter: oracle
