"""The shared SparseNav config vocabulary: the field names and component names an
ablation row may use, whether or not they are implemented yet.

A row naming a field or component of this vocabulary that the code does not have yet is MISSING
(listed in the report with the reason); a name outside it is a typo, refused with the valid names.
"""

from __future__ import annotations

from typing import Any

#: ``SparseNavConfig`` fields: the enumerated ones with every name the vocabulary defines
ENUMERATED: dict[str, tuple[str, ...]] = {
    "decision_maker": ("oracle", "log-replay", "language-rules", "vlm"),
    "candidate_set": ("local", "frontier", "frontier+front", "frontier+front+sides"),
    "bev_view": ("global_north_up", "agent_north_up", "agent_heading_up"),
    "instruction_manager": ("rules", "annotated", "llm"),
    "instruction_mode": ("subinstructions", "full"),
    "semantic_scope": ("none", "dense", "instruction"),
    "schedule": ("continuous", "periodic", "on-demand"),
    "trigger": ("periodic", "visibility", "subinstruction"),
    "segmenter": ("oracle", "box", "vlm-coarse", "sam3"),
}
#: typed fields: (type, minimum for counts)
TYPED: dict[str, type] = {"progress_tracking": bool, "frame_memory": int, "landmark_memory": bool}
#: mapping-valued fields, validated by the component they configure
MAPPINGS: tuple[str, ...] = ("decision_maker_config", "instruction_manager_config", "trigger_config", "segmenter_config",
                            "memory", "visibility")

FIELDS: tuple[str, ...] = (*ENUMERATED, *TYPED, *MAPPINGS)


def check_value(key: str, value: Any) -> str | None:
    """Why ``value`` is not a vocabulary value of ``key`` (``None`` when it is, or the field is free)."""
    if key in ENUMERATED and value not in ENUMERATED[key]:
        return f"{key} = {value!r} is not a name of the shared vocabulary; valid names: {', '.join(ENUMERATED[key])}"
    if key in TYPED:
        tp = TYPED[key]
        ok = isinstance(value, tp) and not (tp is int and isinstance(value, bool))
        if not ok or (tp is int and value < 0):
            return f"{key} = {value!r}: expected {'a count >= 0' if tp is int else 'true or false'}"
    if key in MAPPINGS and value is not None and not isinstance(value, dict):
        return f"{key} = {value!r}: expected a mapping"
    return None
