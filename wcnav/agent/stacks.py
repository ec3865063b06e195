"""The shipped agents: the paper's controllers (fuzzy go-to-goal, DVZ avoidance, the hysteresis
switch) on each localizer — the paper's particle filter (``paper``), filterpy's EKF and UKF
(``paper-ekf``, ``paper-ukf``) and dead reckoning alone (``odometry``). Each is a factory
``(spec, seed) -> agent`` that :mod:`wcnav.agent.registry` names in ``SHIPPED``."""
from __future__ import annotations

from wcnav.agent.localizers.dead_reckoning import DeadReckoning
from wcnav.agent.localizers.kalman_params import KalmanParams
from wcnav.agent.navigator import Navigator
from wcnav.agent.protocol import AgentSpec
from wcnav.agent.registry import NoParams, validate_params


def paper(spec: AgentSpec, seed: int = 0) -> Navigator:
    """The paper's navigator (fuzzy go-to-goal, DVZ avoidance, particle filter). Its parameters
    are the ``[agent]`` table's own fields; ``[agent.params]`` must be empty."""
    validate_params(NoParams, spec)
    return Navigator(spec, seed=seed)


def _on_kalman(spec: AgentSpec, seed: int, name: str) -> Navigator:
    # filterpy and scipy.stats imported here: the other agents' runs do without them (67 MB)
    from wcnav.agent.localizers import kalman

    params = validate_params(KalmanParams, spec)
    cls: type[kalman.EKFLocalizer] | type[kalman.UKFLocalizer] = getattr(kalman, name)
    return Navigator(spec, seed=seed, localizer=lambda s: cls.from_spec(s, params))


def paper_ekf(spec: AgentSpec, seed: int = 0) -> Navigator:
    """Agent ``paper-ekf``: the paper's controllers (fuzzy go-to-goal, DVZ, hysteresis) on the
    EKF's estimate; ``[agent.params]`` are :class:`KalmanParams`."""
    return _on_kalman(spec, seed, "EKFLocalizer")


def paper_ukf(spec: AgentSpec, seed: int = 0) -> Navigator:
    """Agent ``paper-ukf``: the paper's controllers on the UKF's estimate."""
    return _on_kalman(spec, seed, "UKFLocalizer")


def odometry(spec: AgentSpec, seed: int = 0) -> Navigator:
    """Agent ``odometry``: the paper's controllers on dead reckoning alone (the paper's Fig. 5
    baseline); ``[agent.params]`` must be empty."""
    validate_params(NoParams, spec)
    return Navigator(spec, seed=seed, localizer=DeadReckoning.from_spec)


# the schema of each factory's [agent.params], for `wcnav check` (registry.check_params)
paper.params_model = NoParams            # type: ignore[attr-defined]
odometry.params_model = NoParams         # type: ignore[attr-defined]
paper_ekf.params_model = KalmanParams    # type: ignore[attr-defined]
paper_ukf.params_model = KalmanParams    # type: ignore[attr-defined]
