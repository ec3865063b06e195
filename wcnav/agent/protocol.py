"""The agent protocol: what wcnav asks of a navigation stack, and what it may know (docs/agents.md).

An agent is any object with ``reset()`` and ``__call__(timestep) -> action`` (a ``dm_env.TimeStep``
in, the environment's action out: [left, right] wheel angular speeds in rad/s), and optionally
``telemetry() -> Telemetry`` (what it believes, for the metrics, logs and plots) and
``attachments() -> dict[str, str]`` (text files recorded with the run, e.g. its rule base).
Everything downstream of the agent — metrics, verdicts, the MCAP writer, plots, replay — reads
:class:`Telemetry` and nothing else of it. A field left ``None`` means "this agent does not give
it": the metrics and topics built on it are absent and listed as unavailable, never made up.

An agent is built by a factory ``factory(spec: AgentSpec, seed: int) -> Agent`` from an
:class:`AgentSpec`: what a real chair's software knows, built from a scenario with no truth in it.

The paper's Navigator localizes through a :class:`Localizer`, so that another filter can be
dropped under the paper's controllers.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar, Final, Literal, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from wcnav.engines import sonar_model

if TYPE_CHECKING:                 # types only: the protocol imports nothing of the worlds
    import dm_env

    from wcnav import config

Array = NDArray[np.float64]

# the modes of the paper's navigator (Telemetry.mode of the shipped agents; another agent's modes
# are its own strings): fuzzy go-to-goal, DVZ avoidance (sec. 3.4's hysteresis switch), stopped
Mode = Literal["goal", "avoid", "stopped", "localize"]
GOAL: Final = "goal"
AVOID: Final = "avoid"
STOPPED: Final = "stopped"
LOCALIZE: Final = "localize"           # arrival withheld, looking for a landmark (wcnav.agent.arrival)
MODES: tuple[Mode, ...] = (GOAL, AVOID, STOPPED, LOCALIZE)


@dataclass
class Telemetry:
    """What an agent reports after a step. Every field is optional: None = not given."""
    estimate: Array | None = None               # (3,) x, y, theta (m, m, rad), world frame
    estimate_cov: Array | None = None           # (3, 3) covariance of the estimate
    odometry: Array | None = None               # (3,) dead-reckoned pose, world frame
    particles: Array | None = None              # (N, 3) x, y, theta
    weights: Array | None = None                # (N,) normalized weights of the particles
    mode: str | None = None                     # e.g. "goal" / "avoid" / "stopped"
    events: tuple[str, ...] = ()                # what happened since the last step
    zone: Array | None = None                   # (M, 2) polygon, chair frame (the DVZ boundary)
    scalars: dict[str, float] = field(default_factory=dict)   # name -> value, for plots and /agent/state
    arrived: bool | None = None                 # the agent believes it has arrived

    # the fields and the JSON type of each, from which the log's /agent/state schema is made
    KINDS: ClassVar[dict[str, str]] = {
             "estimate": "pose", "estimate_cov": "matrix", "odometry": "pose", "particles": "matrix",
             "weights": "vector", "mode": "string", "events": "strings", "zone": "matrix",
             "scalars": "numbers", "arrived": "boolean"}

    def given(self) -> set[str]:
        """The names of the fields this telemetry gives."""
        out = {k for k in self.KINDS if getattr(self, k) is not None}
        if not self.events:
            out.discard("events")
        if not self.scalars:
            out.discard("scalars")
        return out


@runtime_checkable
class Agent(Protocol):
    """``reset()``, then ``agent(timestep) -> action`` once per control period."""

    def reset(self) -> None: ...

    def __call__(self, timestep: dm_env.TimeStep) -> Array: ...


NO_TELEMETRY = Telemetry()


def telemetry(agent: object) -> Telemetry:
    """The agent's telemetry, or an empty one for an agent that gives none."""
    get = getattr(agent, "telemetry", None)
    if get is None:
        return NO_TELEMETRY
    t = get()
    if not isinstance(t, Telemetry):
        raise TypeError(f"{type(agent).__name__}.telemetry() returned {type(t).__name__}, not wcnav.Telemetry")
    return t


def attachments(agent: object) -> dict[str, str]:
    """Text files the agent wants recorded with its run (name -> text); none by default."""
    get = getattr(agent, "attachments", None)
    return dict(get()) if get is not None else {}


@dataclass(frozen=True)
class AgentSpec:
    """What the chair's own software knows: never the world's truth.

    ``chair`` is the nominal chair (``wcnav.config.Chair`` without its ``errors``), ``sensors``
    the sonar layout and model, ``encoder_ticks_per_rev`` the encoders' resolution, ``known_map``
    the obstacles marked ``known``, ``start`` the believed start pose, ``target`` and
    ``waypoints`` the goals, ``control_period`` in s, ``agent`` the scenario's ``[agent]`` table
    (``kind``, ``params`` and the paper agent's parameters). Not in it: ``chair.errors`` (true
    wheel radii, track, slip, start spread), ``physics``, the floor, unknown obstacles. With the
    ``engine`` the chair runs in, ``sensors.model`` is the sonar model it has there (the chair
    knows its own sensors: ``[sensors] model``, else that world's default); without, it is the
    scenario's (None: not known, the agent assumes the paper's ideal sonar)."""
    scenario: str
    chair: config.Chair                       # its ``errors`` is None
    encoder_ticks_per_rev: int
    sensors: config.Sensors
    known_map: tuple[config.Wall | config.Box | config.Cylinder, ...]
    start: config.Pose
    target: config.Target
    waypoints: tuple[tuple[float, float], ...]
    control_period: float
    agent: config.AgentSettings

    @classmethod
    def from_scenario(cls, scenario: config.Scenario, engine: str | None = None) -> AgentSpec:
        chair = scenario.chair.model_copy(update={"errors": None})
        sensors = scenario.sensors.model_copy(deep=True)
        if engine is not None:
            sensors = sensors.model_copy(update={"model": sonar_model(sensors, engine)})
        return cls(scenario=scenario.name, chair=chair,
                   encoder_ticks_per_rev=scenario.chair.errors.encoder_ticks_per_rev,
                   sensors=sensors,
                   known_map=tuple(o.model_copy() for o in scenario.obstacles if o.known),
                   start=scenario.start.model_copy(), target=scenario.target.model_copy(),
                   waypoints=tuple((w[0], w[1]) for w in scenario.waypoints),
                   control_period=float(scenario.agent.control_period),
                   agent=scenario.agent.model_copy(deep=True))

    @property
    def params(self) -> dict[str, Any]:
        """The scenario's ``[agent.params]`` table, for the agent to validate."""
        return dict(self.agent.params)


@dataclass(frozen=True)
class LocalizerTelemetry:
    """A :class:`Localizer`'s part of the agent's :class:`Telemetry` (``Localizer.telemetry()``).
    Every field is optional: None (or empty) = not given. The Navigator copies ``estimate_cov``,
    ``particles`` and ``weights`` into its Telemetry, appends ``scalars`` to its own and
    ``events`` after its own; the collision monitor reads the spread of the estimate from
    ``estimate_cov``, else from ``particles`` and ``weights``."""
    estimate_cov: Array | None = None           # (3, 3) covariance of the estimate
    particles: Array | None = None              # (N, 3) x, y, theta
    weights: Array | None = None                # (N,) normalized weights of the particles
    scalars: dict[str, float] = field(default_factory=dict)   # name -> value (finite)
    events: tuple[str, ...] = ()                # what happened in the last update, e.g. "localization lost"


class Localizer(Protocol):
    """The Navigator's pose estimator (the paper's particle filter, or another filter), built by a
    factory ``localizer(spec: AgentSpec) -> Localizer``.

    The Navigator calls, in this order:

    1. ``reset(pose, rng)`` whenever the Navigator resets — when it is built, on its own
       ``reset()`` and at the first step of every episode (so possibly several times in a row):
       ``pose`` is the believed start (x, y, theta), ``rng`` the Navigator's own seeded generator
       (the one stream the localizer may draw from, so that a run is reproducible);
    2. then once per control period:

       - ``predict(d_left, d_right)`` with the encoder increments (m, both wheels, nominal
         radii) — not on the first step of an episode;
       - ``update(ranges, fresh=...)`` with the sonar ranges (m; the maximum range means no
         echo) — on every step, the first included. ``fresh`` is given only when some sensors
         did not fire this period: a boolean per sensor, True for the readings taken since the
         last update (``range_age`` below the control period). It returns whether the readings
         changed the estimate;
       - ``estimate()`` -> (3,) x, y, theta: the pose the controllers act on (unless the
         scenario sets ``agent.use_estimate = false``);
       - ``telemetry()`` -> :class:`LocalizerTelemetry`, after ``update`` (the collision monitor,
         when on, reads it during the step; the Navigator's own ``telemetry()`` after it).
    """

    def reset(self, pose: Array, rng: np.random.Generator) -> None: ...

    def predict(self, d_left: float, d_right: float) -> None: ...

    def update(self, ranges: Array, fresh: NDArray[np.bool_] | None = None) -> bool: ...

    def estimate(self) -> Array: ...

    def telemetry(self) -> LocalizerTelemetry: ...
