# The SparseNav default (METHOD.md; HELPERS.md shared vocabulary): every ablation row overrides a few
# of these fields. Decisions by `language-rules` until a VLM reply cache exists; `oracle` segmentation
# (mask grounding from the simulator's object ids) is a named stand-in for SAM 3.
policy: sparsenav
policy_config:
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
