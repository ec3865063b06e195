"""``[agent.params]`` of the Kalman-filter agents (:mod:`wcnav.agent.localizers.kalman`), apart from
the filters: naming the schema (``wcnav check``, the registry) does not import filterpy and
scipy.stats (67 MB), which only a Kalman agent's run needs."""
from __future__ import annotations

import math

from pydantic import BaseModel, ConfigDict, Field


class KalmanParams(BaseModel):
    """``[agent.params]`` of the ``paper-ekf`` / ``paper-ukf`` agents."""
    model_config = ConfigDict(extra="forbid")
    gate_probability: float = Field(
        0.99, gt=0, le=1, description="an echo is used when y^2/S is within this chi-square(1) quantile (1: no gate)")
    jacobian: str = Field("analytic", pattern="^(analytic|central)$",
                          description="EKF range Jacobian: the hit surface's normal, or central differences")
    lost_window: int = Field(20, ge=1, description="the last this many control steps with echoes ...")
    lost_fraction: float = Field(0.5, gt=0, le=1, description="... in which more than this fraction of the echoes "
                                                            "fell outside the gate: the filter reports itself lost")
    range_std: float = Field(0.3, gt=0, description="m, std of the range model's error, R = range_std^2 I: the "
                             "sonar's noise, the cone's ray spacing and the linearization (docs/estimators.md)")
    ukf_alpha: float = Field(0.5, gt=0, le=1, description="UKF: Merwe's alpha (sigma-point spread)")
    ukf_beta: float = Field(2.0, ge=0, description="UKF: Merwe's beta (2: optimal for a Gaussian)")
    ukf_kappa: float = Field(0.0, description="UKF: Merwe's kappa")

    @property
    def gate(self) -> float:
        """The chi-square(1) bound on y^2 / S."""
        from scipy.stats import chi2
        return math.inf if self.gate_probability >= 1.0 else float(chi2.ppf(self.gate_probability, 1))
