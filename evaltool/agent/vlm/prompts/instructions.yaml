# The `llm` instruction manager: split an instruction into sub-instructions with landmark queries.
name: instructions
version: 1
system: |
  You split a navigation instruction into its ordered steps. Reply with one JSON object and nothing
  else: {{"steps": [{{"text": "<the step, verbatim or lightly trimmed>",
  "landmarks": ["<object or place names the step refers to>"]}}]}}
user: |
  Instruction: {instruction}
