"""Channels of an episode log and their schemas (documented field by field in docs/episode-log.md).

Images use Foxglove's well-known schemas in the ``protobuf`` encoding through the official generated
classes (:mod:`evaltool.logs.protobuf`); every other channel is JSON with a JSON Schema: Foxglove's own
(``foxglove.*``, time as ``{sec, nsec}``) where one exists, ours (``evaltool.*``) otherwise.
"""

from __future__ import annotations

import json
from dataclasses import dataclass

from evaltool.logs.protobuf import message_class

#: version of the log layout; the reader refuses logs with a newer major version
LOG_SCHEMA_VERSION = 1
#: the MCAP profile string of an episode log
LOG_PROFILE = "evaltool.episode"
#: name of the MCAP metadata record with the log's header fields
METADATA_NAME = "evaltool"

WORLD_FRAME = "world"  # Habitat world frame (y up)
BASE_FRAME = "base"
CAMERA_FRAME = "camera"  # OpenCV optical frame
ROS_MAP_FRAME = "map"  # z-up frame for Foxglove's 3-D panel (static transform map -> world)


@dataclass(frozen=True)
class Channel:
    """One channel: topic, schema name, schema encoding and message encoding; ``small`` channels are
    written in their own chunks so a trajectory pass never decompresses an image chunk (the large ones:
    images and the cumulative ``/agent/path``)."""

    topic: str
    schema: str
    small: bool
    encoding: str = "json"  # message encoding: "json" or "protobuf"

    @property
    def schema_encoding(self) -> str:
        return "protobuf" if self.encoding == "protobuf" else "jsonschema"


EPISODE = Channel("/episode", "evaltool.Episode", True)
STEP = Channel("/agent/step", "evaltool.Step", True)
TF = Channel("/tf", "foxglove.FrameTransform", True)
DECISION = Channel("/agent/decision", "evaltool.Decision", True)
CANDIDATES = Channel("/agent/candidates", "evaltool.Candidates", True)
PROGRESS = Channel("/agent/progress", "evaltool.SubInstructionProgress", True)
TRIGGER = Channel("/perception/trigger", "evaltool.TriggerEvent", True)
SEGMENTATION = Channel("/perception/segmentation", "evaltool.SegmentationCall", True)
LANDMARKS = Channel("/memory/landmarks", "foxglove.SceneUpdate", True)
DEPTH_CALIBRATION = Channel("/camera/depth/calibration", "foxglove.CameraCalibration", True)
RGB_CALIBRATION = Channel("/camera/rgb/calibration", "foxglove.CameraCalibration", True)
DEPTH = Channel("/camera/depth", "foxglove.RawImage", False, "protobuf")
RGB = Channel("/camera/rgb", "foxglove.CompressedImage", False, "protobuf")
BEV = Channel("/agent/bev", "foxglove.CompressedImage", False, "protobuf")
#: the executed path so far (every step's pose), for Foxglove's 3-D panel; grows with the episode, so it
#: stays out of the small chunks a trajectory pass reads
PATH = Channel("/agent/path", "foxglove.PosesInFrame", False)
#: privileged per-frame truth for replayed trigger precision/recall (evaltool.logs.truth)
TRUTH_VISIBILITY = Channel("/truth/visibility", "evaltool.VisibilityTruth", True)
TRUTH_OBJECTS = Channel("/truth/objects", "evaltool.ObjectTruth", True)
#: the instance image of each recorded frame (16UC1, value = object id + 1, 0 = no object); privileged
TRUTH_INSTANCES = Channel("/truth/instances", "foxglove.RawImage", False, "protobuf")

CHANNELS: tuple[Channel, ...] = (
    EPISODE, STEP, TF, DECISION, CANDIDATES, PROGRESS, TRIGGER, SEGMENTATION, LANDMARKS,
    DEPTH_CALIBRATION, RGB_CALIBRATION, DEPTH, RGB, BEV, PATH, TRUTH_VISIBILITY, TRUTH_OBJECTS,
    TRUTH_INSTANCES,
)  # fmt: skip
BY_TOPIC = {c.topic: c for c in CHANNELS}
#: what a trajectory-only pass reads
TRAJECTORY_TOPICS = (EPISODE.topic, STEP.topic, DECISION.topic)


def foxglove_time(t_ns: int) -> dict[str, int]:
    sec, nsec = divmod(int(t_ns), 1_000_000_000)
    return {"sec": sec, "nsec": nsec}


def from_foxglove_time(t: dict) -> int:
    return int(t["sec"]) * 1_000_000_000 + int(t["nsec"])


# --- JSON schemas --------------------------------------------------------------------------------------

_NUM = {"type": "number"}
_INT = {"type": "integer"}
_STR = {"type": "string"}
_BOOL = {"type": "boolean"}
_TIME = {
    "type": "object",
    "title": "time",
    "properties": {"sec": {"type": "integer", "minimum": 0}, "nsec": {"type": "integer", "minimum": 0}},
    "required": ["sec", "nsec"],
}
_VEC3 = {"type": "object", "properties": {"x": _NUM, "y": _NUM, "z": _NUM}, "required": ["x", "y", "z"]}
_QUAT = {
    "type": "object",
    "properties": {"x": _NUM, "y": _NUM, "z": _NUM, "w": _NUM},
    "required": ["x", "y", "z", "w"],
}
_POSE = {"type": "object", "properties": {"position": _VEC3, "orientation": _QUAT}, "required": ["position", "orientation"]}
_COLOR = {
    "type": "object",
    "properties": {"r": _NUM, "g": _NUM, "b": _NUM, "a": _NUM},
    "required": ["r", "g", "b", "a"],
}
_POINT3 = {"type": "array", "items": _NUM, "minItems": 3, "maxItems": 3, "description": "metres, Habitat frame"}
_NULLABLE_NUM = {"type": ["number", "null"]}


def _obj(title: str, description: str, properties: dict, required: list[str] | None = None) -> dict:
    return {
        "title": title,
        "description": description,
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "type": "object",
        "properties": properties,
        "required": list(properties) if required is None else required,
    }


_ENTITY_ARRAYS = ("arrows", "cubes", "spheres", "cylinders", "lines", "triangles", "texts", "models")

JSON_SCHEMAS: dict[str, dict] = {
    "foxglove.FrameTransform": _obj(
        "foxglove.FrameTransform",
        "A transform between two reference frames in 3D space",
        {
            "timestamp": _TIME,
            "parent_frame_id": _STR,
            "child_frame_id": _STR,
            "translation": _VEC3,
            "rotation": _QUAT,
        },
    ),
    "foxglove.PosesInFrame": _obj(
        "foxglove.PosesInFrame",
        "An array of timestamped poses for an object or reference frame in 3D space",
        {"timestamp": _TIME, "frame_id": _STR, "poses": {"type": "array", "items": _POSE}},
    ),
    "foxglove.CameraCalibration": _obj(
        "foxglove.CameraCalibration",
        "Camera calibration parameters",
        {
            "timestamp": _TIME,
            "frame_id": _STR,
            "width": {"type": "integer", "minimum": 0},
            "height": {"type": "integer", "minimum": 0},
            "distortion_model": _STR,
            "D": {"type": "array", "items": _NUM},
            "K": {"type": "array", "items": _NUM, "minItems": 9, "maxItems": 9},
            "R": {"type": "array", "items": _NUM, "minItems": 9, "maxItems": 9},
            "P": {"type": "array", "items": _NUM, "minItems": 12, "maxItems": 12},
        },
    ),
    "foxglove.SceneUpdate": _obj(
        "foxglove.SceneUpdate",
        "An update to the entities displayed in a 3D scene",
        {
            "deletions": {
                "type": "array",
                "items": {
                    "type": "object",
                    "properties": {"timestamp": _TIME, "type": _INT, "id": _STR},
                    "required": ["timestamp", "type", "id"],
                },
            },
            "entities": {
                "type": "array",
                "items": {
                    "type": "object",
                    "properties": {
                        "timestamp": _TIME,
                        "frame_id": _STR,
                        "id": _STR,
                        "lifetime": {
                            "type": "object",
                            "properties": {"sec": _INT, "nsec": _INT},
                            "required": ["sec", "nsec"],
                        },
                        "frame_locked": _BOOL,
                        "metadata": {
                            "type": "array",
                            "items": {
                                "type": "object",
                                "properties": {"key": _STR, "value": _STR},
                                "required": ["key", "value"],
                            },
                        },
                        **{name: {"type": "array", "items": {"type": "object"}} for name in _ENTITY_ARRAYS},
                    },
                    "required": ["timestamp", "frame_id", "id", "lifetime", "frame_locked", "metadata", *_ENTITY_ARRAYS],
                },
            },
        },
    ),
    "evaltool.Episode": _obj(
        "evaltool.Episode",
        "The episode record: a VLN-CE episode record plus gt_locations; metres, Habitat frame (y up)",
        {
            "schema_version": _INT,
            "episode_id": _STR,
            "scene_id": _STR,
            "split": {"type": ["string", "null"]},
            "start_position": _POINT3,
            "start_rotation": {"type": "array", "items": _NUM, "minItems": 4, "maxItems": 4},
            "instruction": {
                "type": "object",
                "description": "as in VLN-CE episode files",
                "properties": {"instruction_text": _STR, "instruction_tokens": {"type": "array", "items": _INT}},
                "required": ["instruction_text"],
            },
            "sub_instructions": {
                "type": "array",
                "items": {
                    "type": "object",
                    "properties": {
                        "text": _STR,
                        "landmarks": {"type": "array", "items": _STR},
                        "landmark_ids": {"type": "array", "items": _STR},
                    },
                    "required": ["text"],
                },
            },
            "goals": {
                "type": "array",
                "items": {
                    "type": "object",
                    "properties": {"position": _POINT3, "radius": _NULLABLE_NUM},
                    "required": ["position", "radius"],
                },
            },
            "reference_path": {"type": "array", "items": _POINT3},
            "gt_locations": {"type": ["array", "null"], "items": _POINT3},
            "trajectory_id": {"type": ["string", "null"]},
            "landmarks": {"type": "array", "items": {"type": "object"}},
            "info": {"type": "object"},
        },
        ["schema_version", "episode_id", "scene_id", "start_position", "start_rotation", "instruction", "goals"],
    ),
    "evaltool.Step": _obj(
        "evaltool.Step",
        "One step record: the pose after an action (the first record is the start pose)",
        {
            "timestamp": _TIME,
            "step_index": {"type": "integer", "minimum": 0},
            "position": _POINT3,
            "heading": {"type": ["number", "null"], "description": "radians, Habitat convention"},
            "action": {"type": ["string", "null"], "description": "STOP, FORWARD, LEFT, ... or null"},
            "stop": _BOOL,
            "distance_to_goal": {"type": ["number", "null"], "description": "metres, simulator-logged"},
        },
    ),
    "evaltool.Decision": _obj(
        "evaltool.Decision",
        "One decision of the decision maker",
        {
            "timestamp": _TIME,
            "step_index": _INT,
            "candidate_id": {"type": ["integer", "string", "null"]},
            "target": {"type": ["array", "null"], "items": _NUM, "description": "metres, Habitat frame"},
            "rationale": _STR,
            "cache_key": {"type": ["string", "null"]},
            "subinstruction_complete": _BOOL,
            "stop": _BOOL,
            "decision_maker": _STR,
        },
        ["timestamp", "step_index", "candidate_id", "rationale", "stop"],
    ),
    "evaltool.Candidates": _obj(
        "evaltool.Candidates",
        "The candidate set C_t = C_F u C_L at one decision",
        {
            "timestamp": _TIME,
            "step_index": _INT,
            "candidates": {
                "type": "array",
                "items": {
                    "type": "object",
                    "properties": {"id": {"type": ["integer", "string"]}, "kind": _STR, "position": _POINT3},
                    "required": ["id", "kind", "position"],
                },
            },
        },
    ),
    "evaltool.SubInstructionProgress": _obj(
        "evaltool.SubInstructionProgress",
        "Instruction progress q_t",
        {
            "timestamp": _TIME,
            "step_index": _INT,
            "active_index": _INT,
            "completed": {"type": "array", "items": _BOOL},
            "query": {"type": "array", "items": _STR},
        },
    ),
    "evaltool.TriggerEvent": _obj(
        "evaltool.TriggerEvent",
        "One evaluation of the grounding trigger (z_t)",
        {
            "timestamp": _TIME,
            "step_index": _INT,
            "decision": {"type": ["integer", "null"], "description": "decision index (0-based)"},
            "trigger": _STR,
            "fired": _BOOL,
            "query": {"type": "array", "items": _STR},
            "active": {"type": "array", "items": _STR,
                       "description": "the active sub-instruction's labels (no look-ahead)"},
            "lookahead": {"type": "array", "items": _STR,
                          "description": "labels the query adds beyond the active ones (the next sub-goal's)"},
            "judged": {"type": "array", "items": _STR, "description": "labels judged visible"},
            "visible": {"type": ["array", "null"], "items": _INT,
                        "description": "object ids of queried categories truly visible (null: no ground truth)"},
            "relevant": {"type": ["array", "null"], "items": _INT,
                         "description": "visible objects relevant to the active sub-instruction (trigger P/R)"},
            "prompted": {"type": ["array", "null"], "items": _INT,
                         "description": "the relevant objects a query label names (a call now prompts for them)"},
            "relevant_unlocalized": {"type": ["array", "null"], "items": _INT,
                                     "description": "visible gold landmarks of a queried label (look-ahead included) "
                                                    "not yet reliably localized (the per-decision variant)"},
            "reason": _STR,
        },
    ),
    "evaltool.SegmentationCall": _obj(
        "evaltool.SegmentationCall",
        "One call of the open-vocabulary segmenter",
        {
            "timestamp": _TIME,
            "step_index": _INT,
            "segmenter": _STR,
            "query": {"type": "array", "items": _STR},
            "pixels": {"type": "integer", "description": "pixels of the image passed in"},
            "masks": _INT,
            "seconds": {"type": "number", "description": "wall time of the call (s)"},
            "entries": {
                "type": "array",
                "description": "memory entries this call created or updated, their new state",
                "items": {
                    "type": "object",
                    "properties": {"id": _INT, "label": _STR, "center": _POINT3, "count": _INT, "reliable": _BOOL},
                    "required": ["id", "label", "center"],
                },
            },
        },
    ),
    "evaltool.VisibilityTruth": _obj(
        "evaltool.VisibilityTruth",
        "Privileged truth of one recorded frame: object instances in view (instance image) and the "
        "benchmark's active sub-instruction with its landmark ids",
        {
            "timestamp": _TIME,
            "step_index": _INT,
            "source": {"type": "string", "description": "instance_image"},
            "image_pixels": {"type": "integer", "description": "pixels of the instance image"},
            "objects": {
                "type": "array",
                "items": {
                    "type": "object",
                    "properties": {"id": _STR, "category": _STR, "pixels": {"type": "integer", "minimum": 1}},
                    "required": ["id", "category", "pixels"],
                },
            },
            "active_index": {"type": ["integer", "null"], "description": "benchmark sub-instruction, from path progress"},
            "active_landmark_ids": {"type": "array", "items": _STR},
            "progress_index": {"type": ["integer", "null"], "description": "nearest gt location index, monotone"},
        },
        ["timestamp", "step_index", "objects", "active_index", "active_landmark_ids"],
    ),
    "evaltool.ObjectTruth": _obj(
        "evaltool.ObjectTruth",
        "Privileged truth of objects seen for the first time: category and box centre",
        {
            "timestamp": _TIME,
            "step_index": _INT,
            "objects": {
                "type": "array",
                "items": {
                    "type": "object",
                    "properties": {"id": _STR, "category": _STR, "center": _POINT3,
                                   "extents": {"type": "array", "items": _NUM, "minItems": 3, "maxItems": 3}},
                    "required": ["id", "category", "center"],
                },
            },
        },
        ["timestamp", "step_index", "objects"],
    ),
}


def schema_bytes(channel: Channel) -> bytes:
    """The schema record data of a channel (JSON Schema text or the official protobuf FileDescriptorSet)."""
    if channel.encoding == "protobuf":
        from mcap_protobuf.schema import build_file_descriptor_set


        return build_file_descriptor_set(message_class(channel.schema)).SerializeToString()
    return json.dumps(JSON_SCHEMAS[channel.schema], separators=(",", ":")).encode()


def missing_required(message: dict, schema_name: str) -> list[str]:
    """Top-level required fields of ``schema_name`` that ``message`` lacks (a light validation)."""
    schema = JSON_SCHEMAS[schema_name]
    return [k for k in schema["required"] if k not in message]
