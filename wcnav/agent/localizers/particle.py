"""Localizers for the paper's Navigator (the :class:`wcnav.agent.protocol.Localizer` interface).

:class:`ParticleLocalizer` is the paper's particle filter (sec. 4, eqs. 15-23) behind that
interface. A localizer factory is ``factory(spec: AgentSpec) -> Localizer``; the Navigator calls
``reset(pose, rng)`` at the start of every episode with its own seeded generator.
"""
from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from wcnav import config, geometry
from wcnav.agent.particle_filter import ParticleFilter
from wcnav.agent.protocol import AgentSpec, Array, LocalizerTelemetry


def sonar_echoes(sonar: geometry.Sonar, sensors: config.Sensors, known_map: Iterable[Any]) -> geometry.Sonar:
    """The particles' expected readings (eq. 18) as the chair's ultrasonic sonar returns them
    (``expected = "sensor"``): the echo loss of smooth shapes beyond their critical angle, the
    beam pattern and the blind zone of ``[sensors.ultrasonic]`` (docs/sensors.md, rules 1-3).
    Rough and diffuse shapes always echo here (the cone's nearest point): a rough cylinder's
    edge echo at 45 deg is lost or not within the particles' spread of pose, and expecting
    nothing there cost paper-fig3's estimate (physics, 20 seeds: median 0.16 m against the cone's
    0.11; 0.09 so); the silent smooth wall is what the doorways needed."""
    u = sensors.ultrasonic
    critical = [u.critical_angle[ob.surface] if ob.surface == "smooth" else math.pi / 2
                for ob in geometry.shape_obstacles(known_map)]
    return sonar.with_echoes(critical, u.beam_edge_range, u.blind_zone)


def expected_sonar(spec: AgentSpec) -> geometry.Sonar:
    """The sonar whose readings the filter expects (``agent.localization.expected``): the chair's
    ultrasonic echo (:func:`sonar_echoes`) with ``"sensor"`` and an ultrasonic sonar, else the exact cone."""
    sonar = geometry.Sonar.from_config(spec.sensors)
    if spec.agent.localization.expected == "sensor" and spec.sensors.model == "ultrasonic":
        return sonar_echoes(sonar, spec.sensors, spec.known_map)
    return sonar


class ParticleLocalizer:
    """The particle filter on the known map, with the agent's sonar model."""

    def __init__(self, spec: AgentSpec) -> None:
        self.cfg = spec.agent.localization
        self.track = spec.chair.track
        self.footprint = spec.chair.footprint
        self.sonar = expected_sonar(spec)
        self.known_map = geometry.Map.from_obstacles(spec.known_map)
        self._pf: ParticleFilter | None = None
        self._telemetry: LocalizerTelemetry | None = None
        self._weights: Array | None = None

    @property
    def pf(self) -> ParticleFilter:
        """The filter of the current episode (made by :meth:`reset`)."""
        if self._pf is None:
            raise RuntimeError("ParticleLocalizer: reset(pose, rng) must be called first")
        return self._pf

    def reset(self, pose: Array, rng: np.random.Generator) -> None:
        self._pf = ParticleFilter(self.cfg, pose, self.track, self.sonar, self.known_map, rng, self.footprint)
        self._telemetry = None
        self._weights = None

    def predict(self, d_left: float, d_right: float) -> None:
        self._telemetry = None
        self.pf.predict(d_left, d_right)

    def update(self, ranges: Array, fresh: NDArray[np.bool_] | None = None) -> bool:
        self._telemetry = None
        self._weights = None
        return self.pf.update(ranges, fresh)

    def _normalized(self) -> Array:
        """The filter's normalized weights, once per update (the estimate and the telemetry ask)."""
        if self._weights is None:
            self._weights = self.pf.weights
        return self._weights

    def estimate(self) -> Array:
        return self.pf.estimate(self._normalized())

    def telemetry(self) -> LocalizerTelemetry:
        """Particles, normalized weights, their covariance and the filter's scalars; computed once
        per step (the collision monitor and the rollout both ask) — after ``predict``, ``update``
        or ``reset`` anew."""
        if self._telemetry is None:
            pf = self.pf
            w = self._normalized()
            self._telemetry = LocalizerTelemetry(particles=pf.particles, weights=w, estimate_cov=pf.covariance(w),
                                                 scalars={"N_eff": pf.n_eff, "pf_updated": float(pf.updated),
                                                          "resampled": float(pf.resampled)})
        return self._telemetry
