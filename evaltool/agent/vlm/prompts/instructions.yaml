# The `llm` instruction manager: split an instruction into sub-instructions with landmark queries.
# `system` is sent verbatim; `user` and `repair` are str.format templates (no literal braces).
name: instructions
version: 2
system: |
  You split a navigation instruction into its ordered steps, one step per motion (walk, turn, go
  through, stop, ...), and name the objects or places each step refers to.
  Reply with one JSON object and nothing else, with the key "steps": the steps in order, each an
  object with
  - "text": the step, verbatim or lightly trimmed from the instruction
  - "landmarks": the names of the objects or places the step refers to (an empty list when it names none)
  For example, for "Walk past the sofa and stop at the door.":
  {"steps": [{"text": "Walk past the sofa", "landmarks": ["sofa"]}, {"text": "stop at the door", "landmarks": ["door"]}]}
user: |
  Instruction: {instruction}
repair: |
  Your reply could not be used: {problem}
  Reply again with exactly one JSON object and no other text, with the key "steps": a non-empty
  list of objects, each with "text" (a string) and "landmarks" (a list of strings).
