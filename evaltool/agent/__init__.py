"""Closed-loop policies for simulator runs (``evaltool run``) and the decision makers they consult.

Importing this package registers every policy in :data:`evaltool.agent.policy.POLICIES` and every
decision maker in :data:`evaltool.agent.decision.DECISION_MAKERS`. Nothing here is imported by
``evaltool score``.
"""

from evaltool.agent import language_rules, log_replay, oracle, reference, sparsenav  # noqa: F401  (register the components)
from evaltool.agent.vlm import instructions as _llm_manager  # noqa: F401  (registers the llm instruction manager)
from evaltool.agent.vlm import maker as _vlm_maker  # noqa: F401  (registers the vlm decision maker)
