# RxR-CE-like benchmark on procedurally generated apartments: longer routes through landmarks,
# richer references ("the grey couch on your right"). Seeds disjoint from each other and from gen-r2r.
name: gen-rxr
description: RxR-CE-like, longer routes via 1-2 landmarks, 4-8 sub-instructions, colours and sides
generator_version: "1.0.0"
style: rxr
preset: rxr           # radius 0.18 m, height 0.88 m, 30 deg turns, no sliding
layout:
  min_rooms: 5
  max_rooms: 7
splits:
  val_unseen:
    seeds: [2000, 2010]
    episodes_per_scene: 10
    geodesic_range: [8.0, 16.0]
    sub_instructions: [4, 8]
    via_landmarks: [1, 2]
  test:
    seeds: [9500, 9510]
    episodes_per_scene: 6
    geodesic_range: [8.0, 16.0]
    sub_instructions: [4, 8]
    via_landmarks: [1, 2]
    wording: heldout   # held-out template bank: phrasings, verbs, relations val_unseen never uses
# --size large (the paper-resolution size): the same splits with more scenes (seeds from the split's
# first seed on) and more episodes per scene; `evaltool datasets build --size large`.
sizes:
  large:
    val_unseen: {scenes: 100, episodes_per_scene: 13}
    test: {scenes: 60, episodes_per_scene: 10}
