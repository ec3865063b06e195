"""The two worlds a scenario runs in: one definition of their names."""
from __future__ import annotations

from typing import Literal, get_args

Engine = Literal["physics", "kinematic"]
ENGINES: tuple[str, ...] = get_args(Engine)
PHYSICS, KINEMATIC = ENGINES
# each world's sonar model when ``[sensors] model`` is not given: the paper's reference; a real sonar
SONAR_DEFAULT: dict[str, str] = {KINEMATIC: "ideal", PHYSICS: "ultrasonic"}


def sonar_model(sensors, engine: str) -> str:
    """The sonar model the chair has in ``engine``: ``[sensors] model``, else that world's default."""
    return sensors.model if sensors.model is not None else SONAR_DEFAULT[engine]
