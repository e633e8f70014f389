# Sent once after a reply that is not valid; the reason is filled in.
name: repair
version: 1
user: |
  Your reply could not be used: {problem}
  Reply again with exactly one JSON object with the keys "candidate" (one of the ids {ids}, or
  null when stopping), "rationale" (a string), "subinstruction_done" (true/false) and "stop"
  (true/false), and no other text.
