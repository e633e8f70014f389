# R2R-CE-like benchmark on procedurally generated apartments (evaltool's embedded default).
# Seeds are [first, last) scene seeds, disjoint across splits: test scenes are held out, nothing is tuned on them.
name: gen-r2r
description: R2R-CE-like, paths 7-12 m geodesic, 2-4 sub-instructions, category names
generator_version: "1.0.0"
style: r2r            # instruction wording: category names, short
preset: r2r           # navigable map and gt follower: radius 0.1 m, height 1.5 m, 15 deg turns, sliding
layout:
  min_rooms: 4        # 3-room flats rarely hold a 7 m path
  max_rooms: 7
splits:
  val_unseen:
    seeds: [1000, 1010]
    episodes_per_scene: 12
    geodesic_range: [7.0, 12.0]
    sub_instructions: [2, 4]
    via_landmarks: [0, 1]
  test:
    seeds: [9000, 9010]
    episodes_per_scene: 6
    geodesic_range: [7.0, 12.0]
    sub_instructions: [2, 4]
    via_landmarks: [0, 1]
    wording: heldout   # held-out template bank: phrasings, verbs, relations val_unseen never uses
# --size large (the paper-resolution size): the same splits with more scenes (seeds from the split's
# first seed on) and more episodes per scene; `evaltool datasets build --size large`.
sizes:
  large:
    val_unseen: {scenes: 100, episodes_per_scene: 13}
    test: {scenes: 60, episodes_per_scene: 10}
