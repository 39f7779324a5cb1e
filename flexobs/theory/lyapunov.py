"""The Lyapunov monitor: V0 of (13), V0' of (18) and the bound (24) along a simulation.

    V0  = ½ (x̃1ᵀ P1 x̃1 + x̃2ᵀ B1(q1) x̃2 + x̃3ᵀ P3 x̃3 + x̃4ᵀ P4 x̃4)                         (13)
    V0' = -x̃1ᵀ P1 H11 x̃1 - x̃2ᵀ (k1 B1(q1) + C1(q1, x̂2 + qd')) x̃2 - x̃3ᵀ P3 H32 x̃3
          - k2 x̃4ᵀ P4 x̃4                                                              (18)
    V0' <= -γ3 ‖w̃‖²   inside region (20): ‖q1'‖ <= α1, ‖x̃2‖ <= α2                      (24)

(18) is V0' along the error equation (12) when the observer's model is the plant's (no model
error); with another plant it is what the observer's own analysis predicts, not the true
derivative.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ArgumentError, ArgumentTypeError
from ..estimators.gains import ObserverGains
from ..io.results import SimulationResult
from ..model.robot import ElasticRobot
from .certificate import Certificate, certify

__all__ = ["LyapunovTrace", "lyapunov_trace", "gains_of"]


@dataclass(frozen=True)
class LyapunovTrace:
    """V0, V0' and the bound (24) at the samples of a simulation.

    Attributes
    ----------
    t : numpy.ndarray, shape (m,)
        Sample times [s].
    V0 : numpy.ndarray, shape (m,)
        V0 of (13) (mixed units: [kg·m²·rad²/s²] from x̃2, weighted squares of the rest).
    V0_dot : numpy.ndarray, shape (m,)
        V0' of (18), same units per [s].
    bound : numpy.ndarray, shape (m,)
        -γ3 ‖w̃‖², the bound (24) on V0' inside region (20) [units of V0 per s].
    w_norm : numpy.ndarray, shape (m,)
        ‖w̃‖, the observer error [rad, rad/s] (mixed units).
    inside_region : numpy.ndarray of bool, shape (m,)
        Whether the sample lies in region (20) of ``certificate``.
    certificate : Certificate
        The certificate whose γ3, α1 and α2 are used.
    robot_name : str
        The robot simulated.
    """

    t: np.ndarray
    V0: np.ndarray
    V0_dot: np.ndarray
    bound: np.ndarray
    w_norm: np.ndarray
    inside_region: np.ndarray
    certificate: Certificate
    robot_name: str

    @property
    def bound_violations(self) -> np.ndarray:
        """Samples inside the region where V0' > bound, shape (m,) of bool."""
        return self.inside_region & (self.V0_dot > self.bound)


def gains_of(result: SimulationResult) -> ObserverGains:
    """The observer gains recorded in a result's settings (``settings["observer"]["gains"]``).

    Parameters
    ----------
    result : SimulationResult
        The simulation.

    Raises
    ------
    ArgumentError
        If the result records no gains (give them to :func:`lyapunov_trace`).
    """
    recorded = result.settings.get("observer", {}).get("gains")
    if not isinstance(recorded, dict):
        raise ArgumentError(
            "the result records no observer gains (settings['observer']['gains']); pass gains="
        )
    return ObserverGains(**recorded)


def lyapunov_trace(
    result: SimulationResult,
    gains: ObserverGains | None = None,
    certificate: Certificate | None = None,
    *,
    robot: ElasticRobot | None = None,
) -> LyapunovTrace:
    """V0, V0' and the bound (24) along ``result`` (module docstring).

    Parameters
    ----------
    result : SimulationResult
        A simulation; x and x̂ in error coordinates (6).
    gains : ObserverGains, optional
        The observer's gains; by default those recorded in ``result.settings``.
    certificate : Certificate, optional
        Gives γ3, α1, α2; by default :func:`flexobs.theory.certify` (paper bound) with α1
        from the result's measured link speed.
    robot : ElasticRobot, optional
        The robot; by default rebuilt from ``result.robot``.

    Returns
    -------
    LyapunovTrace
    """
    if not isinstance(result, SimulationResult):
        raise ArgumentTypeError(f"result must be a SimulationResult, got {type(result).__name__}")
    if robot is None:
        from ..model.registry import robot_from_description

        robot = robot_from_description(result.robot)
    elif not isinstance(robot, ElasticRobot):
        raise ArgumentTypeError(f"robot must be an ElasticRobot, got {type(robot).__name__}")
    if robot.nv != result.n:
        raise ArgumentError(f"robot has {robot.nv} joints, the result {result.n}")
    if gains is None:
        gains = gains_of(result)
    elif not isinstance(gains, ObserverGains):
        raise ArgumentTypeError(f"gains must be ObserverGains, got {type(gains).__name__}")
    if certificate is None:
        certificate = certify(robot, gains, trajectory=result)
    elif not isinstance(certificate, Certificate):
        raise ArgumentTypeError(
            f"certificate must be a Certificate, got {type(certificate).__name__}"
        )
    n = robot.nv
    P1, P3, P4, H11, H32 = (gains.matrix(name, n) for name in ("P1", "P3", "P4", "H11", "H32"))
    k1, k2 = float(gains.k1), float(gains.k2)
    e = result.error  # x̃ = x - x̂, (m, 4, n)
    q1 = result.q1
    v = result.q1_dot_hat  # x̂2 + qd', the velocity of C1 in (18)
    samples = result.t.size
    V0 = np.empty(samples)
    V0_dot = np.empty(samples)
    W1, W3, W4 = P1 @ H11, P3 @ H32, k2 * P4
    for i in range(samples):
        x1, x2, x3, x4 = e[i]
        B1 = robot.B1(q1[i])
        V0[i] = 0.5 * (x1 @ P1 @ x1 + x2 @ B1 @ x2 + x3 @ P3 @ x3 + x4 @ P4 @ x4)  # (13)
        link = k1 * B1 + robot.C1(q1[i], v[i])
        V0_dot[i] = -(x1 @ W1 @ x1 + x2 @ link @ x2 + x3 @ W3 @ x3 + x4 @ W4 @ x4)  # (18)
    w_squared = np.sum(e * e, axis=(1, 2))
    inside = (np.linalg.norm(result.q1_dot, axis=1) <= certificate.alpha1) & (
        np.linalg.norm(e[:, 1], axis=1) <= certificate.alpha2
    )  # region (20)
    return LyapunovTrace(
        t=result.t.copy(),
        V0=V0,
        V0_dot=V0_dot,
        bound=-certificate.gamma3 * w_squared,  # (24)
        w_norm=np.sqrt(w_squared),
        inside_region=inside,
        certificate=certificate,
        robot_name=robot.name,
    )
