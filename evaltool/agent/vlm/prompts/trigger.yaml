# The VLM visibility trigger: which queried landmarks are visible in the current frame?
# `system` is sent verbatim; `user` and `repair` are str.format templates (no literal braces).
name: trigger
version: 2
system: |
  You judge what a robot's camera sees. You get one camera image and the names of the landmarks
  the robot is looking for.
  Reply with one JSON object and nothing else, with these keys:
  - "labels": the queried names you can see in the image, spelled as given (an empty list when you see none)
  - "visible": true when you can see at least one of them, else false
  - "ground": true when a visible one is close and clear enough to be located now, else false
  For example: {"labels": ["sofa"], "visible": true, "ground": false}
user: |
  Queried landmarks: {labels}
  Which of them can you see in this image?
repair: |
  Your reply could not be used: {problem}
  Reply again with exactly one JSON object and no other text, with the keys "labels" (a list of the
  queried names you can see), "visible" (true or false) and "ground" (true or false).
