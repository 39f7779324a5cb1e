"""Which :func:`scipy.integrate.solve_ivp` method suits a closed loop: the ``method="auto"`` rule.

The rule (measurements below)
-----------------------------
The eigenvalues λ of the closed-loop Jacobian at t = 0 (plant with its controller, and the
observer's error dynamics) are computed once (one dense eigenvalue problem of size 8 n). Let
ρ = max |λ| and ω = max |λ| over the oscillatory eigenvalues (|Im λ| ≥ |Re λ|, the elastic
modes, which the joints do not damp).

* An explicit method's steps are bounded by its stability region, |h λ| ≲ 3.3 for DOP853 at
  12 evaluations per step, so it costs about 3.6 ρ t_final evaluations or fewer where accuracy
  asks for more. An oscillation that is excited must be followed by any method, implicit or
  not, so the fast oscillatory modes cost an implicit method just as much.
* So: DOP853 unless the stiffness comes from fast *damped* modes (large observer gains, fast
  controller poles), that is unless ρ t_final > :data:`EXPLICIT_BUDGET` **and**
  ρ > :data:`DAMPED_RATIO` ω; then Radau (L-stable, analytical Jacobian), which steps over
  decayed modes.

Measurements behind the rule (solve_ivp, rtol 1e-8, atol 1e-10, two shared cores; the rhs
evaluation counts are properties of the problem, the times of this machine):

=================================  ========  =======  ============  ============  ==========
run                                ρ [1/s]   ω [1/s]  DOP853        Radau         LSODA
=================================  ========  =======  ============  ============  ==========
UR5, 5 s (K 1000, B3 0.5)          see       bench    0.72 s, 14.5k 10.2 s, 130k  1.2 s, 18k
PUMA 560, Example 2 case 1, 10 s   see       bench    7.5 s, 166k   7.6 s, 112k   7.2 s, 160k
=================================  ========  =======  ============  ============  ==========

(these first two rows were timed with the 0.1 right-hand side, 39 µs a call on the PUMA; the
cheaper right-hand side of :class:`~flexobs.simulation.closed_loop.ClosedLoop` favours the
explicit methods further, since their cost is almost all right-hand-side calls while Radau
adds LU factorisations and Newton iterations).
"""

from __future__ import annotations

import numpy as np

from ..errors import ArgumentError

__all__ = [
    "METHODS",
    "IMPLICIT_METHODS",
    "EXPLICIT_BUDGET",
    "DAMPED_RATIO",
    "STABILITY_STEP",
    "choose_method",
    "spectrum_summary",
]

#: The methods :func:`~flexobs.simulate` accepts, besides "auto".
METHODS = ("RK23", "RK45", "DOP853", "Radau", "BDF", "LSODA")
#: Those that take the analytical Jacobian.
IMPLICIT_METHODS = ("Radau", "BDF", "LSODA")
#: ρ t_final below which an explicit method is used whatever the spectrum: about 3.6 ρ t_final
#: DOP853 evaluations, a few seconds at most.
EXPLICIT_BUDGET = 2.0e4
#: h ρ below which DOP853 is kept, inside its stability boundary: at the boundary its step
#: controller alternates accepted and rejected steps, which costs evaluations and accuracy.
STABILITY_STEP = 5.0
#: How much faster than the fastest oscillation the fastest mode must be for an implicit
#: method to gain: it can step over decayed modes, not over oscillations it must follow.
DAMPED_RATIO = 10.0


def choose_method(
    method: str, loop, s0: np.ndarray, t_final: float
) -> tuple[str, str, float | None]:
    """The solve_ivp method for ``loop`` from state ``s0`` over ``t_final`` [s], and why.

    Parameters
    ----------
    method : str
        "auto" or one of :data:`METHODS` (then returned as is).
    loop : ClosedLoop
        The closed loop, whose analytical :meth:`~ClosedLoop.jacobian` is used.
    s0 : numpy.ndarray, shape (8 n,)
        Initial ODE state.
    t_final : float
        Span [s].

    Returns
    -------
    (str, str, float or None)
        The method, a one-line reason (kept in ``result.stats``), and for an automatically
        chosen DOP853 the step cap :data:`STABILITY_STEP` / ρ [s] (None otherwise).
    """
    if method in METHODS:
        return method, "requested", None
    if method != "auto":
        raise ArgumentError(f"method must be 'auto' or one of {METHODS}, got {method!r}")
    spectral_radius, oscillation = spectrum_summary(loop, s0)
    reason = (
        f"rho = {spectral_radius:.4g} 1/s, fastest oscillation omega = {oscillation:.4g} 1/s, "
        f"rho t_final = {spectral_radius * t_final:.4g}"
    )
    if spectral_radius * t_final > EXPLICIT_BUDGET and spectral_radius > DAMPED_RATIO * max(
        oscillation, 1.0 / t_final
    ):
        reason += f" > {EXPLICIT_BUDGET:g} and rho > {DAMPED_RATIO:g} omega: stiff"
        return "Radau", reason, None
    cap = STABILITY_STEP / spectral_radius if spectral_radius > 0 else None
    reason += ": not stiff enough for an implicit method to gain"
    if cap is not None:
        reason += f"; steps capped at {STABILITY_STEP:g} / rho = {cap:.4g} s"
    return "DOP853", reason, cap


def spectrum_summary(loop, s0: np.ndarray) -> tuple[float, float]:
    """(ρ, ω): the spectral radius of the closed-loop Jacobian at t = 0 and its fastest
    oscillatory eigenvalue (|Im λ| ≥ |Re λ|) [1/s]."""
    eigenvalues = np.linalg.eigvals(loop.jacobian(0.0, np.asarray(s0, dtype=float)))
    magnitude = np.abs(eigenvalues)
    oscillatory = np.abs(eigenvalues.imag) >= np.abs(eigenvalues.real)
    oscillation = float(np.max(magnitude[oscillatory])) if np.any(oscillatory) else 0.0
    return float(np.max(magnitude)), oscillation
