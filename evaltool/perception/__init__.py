"""Instruction-conditioned semantic perception (the paper's loop, steps 2-4).

``instructions`` (``INSTRUCTION_MANAGERS``: sub-goals, landmark queries, progress q_t). Importing this
package registers the components; the SparseNav loop selects them by name.
"""

from evaltool.perception import instructions  # noqa: F401  (register the components)
