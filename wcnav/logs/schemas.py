"""JSON Schemas of the log's JSON topics, generated from the types they carry
(:class:`wcnav.Telemetry`, :class:`wcnav.world.truth.GroundTruth`), so that they cannot drift."""
from __future__ import annotations

import json

from wcnav.agent.protocol import Telemetry
from wcnav.world.truth import GroundTruth

_NUM, _ARR = {"type": "number"}, {"type": "array", "items": {"type": "number"}}
_NULLNUM = {"type": ["number", "null"]}


def encode(schema: dict) -> bytes:
    return json.dumps(schema).encode()


OBSERVATION = {"title": "wcnav.Observation", "type": "object", "properties": {
    "encoders": {"type": "array", "items": {"type": "integer"}, "description": "cumulative ticks [left, right]"},
    "ranges": {**_ARR, "description": "m, one per sensor (max range: no echo), float64 at repr precision"},
    "time": {**_NUM, "description": "s, the observation's time"},
    "step_type": {"type": "integer", "description": "dm_env.StepType: 0 FIRST, 1 MID, 2 LAST"},
    "reward": _NULLNUM, "discount": _NULLNUM}, "required": ["encoders", "ranges", "time", "step_type"]}

# how each kind of Telemetry field is written in /agent/state (particles and zone have their own
# topics; scalars are flattened into the object, one number per name)
_TELEMETRY_JSON = {"pose": {**_ARR, "description": "[x, y, theta] m, m, rad, world frame"},
                   "matrix": {"type": "array", "items": _ARR}, "vector": _ARR, "string": {"type": "string"},
                   "strings": {"type": "array", "items": {"type": "string"}}, "boolean": {"type": "boolean"}}
AGENT_STATE_FIELDS = ("estimate", "estimate_cov", "odometry", "mode", "events", "arrived")


def agent_state() -> dict:
    """/agent/state: the action and the Telemetry fields the agent gives, scalars flattened."""
    props = {"action": {**_ARR, "description": "rad/s, the command [left, right] returned to the world"}}
    for name in AGENT_STATE_FIELDS:
        props[name] = _TELEMETRY_JSON[Telemetry.KINDS[name]]
    return {"title": "wcnav.AgentState", "type": "object", "properties": props,
            "additionalProperties": {**_NUM, "description": "the agent's scalars (Telemetry.scalars)"},
            "required": ["action"]}


def ground_truth() -> dict:
    return GroundTruth.json_schema()


PHYSICS = {"title": "wcnav.PhysicsState", "type": "object", "properties": {
    "time": {**_NUM, "description": "s, MuJoCo data.time"}, "qpos": _ARR, "qvel": _ARR},
    "required": ["time", "qpos", "qvel"]}
