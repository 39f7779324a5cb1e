"""Which :func:`scipy.integrate.solve_ivp` method suits a closed loop: the ``method="auto"`` rule.

The rule
--------
The eigenvalues λ of the closed-loop Jacobian at t = 0 (plant with its controller, and the
observer's error dynamics; one dense eigenvalue problem of size 8 n) give ρ = max |λ| and
ω = max |λ| over the oscillatory eigenvalues (|Im λ| ≥ |Re λ|: the elastic modes, which
nothing in model (1) damps).

* An explicit method's step is bounded by its stability region, h ρ ≲ 5 for DOP853 at 12
  evaluations per step, so it costs about 2.4 ρ t_final evaluations, or more where accuracy
  asks. An oscillation that is excited must be followed by any method, implicit or not, so fast
  *oscillatory* modes cost an implicit method as much, plus its factorisations.
* So: Radau (L-stable, with the analytical Jacobian) only when the stiffness comes from fast
  *damped* modes (large observer gains, fast controller poles), that is when
  ρ t_final > :data:`EXPLICIT_BUDGET` and ρ > :data:`DAMPED_RATIO` ω; DOP853 otherwise, its
  step capped at :data:`STABILITY_STEP` / ρ: at the stability boundary its step controller
  alternates accepted and rejected steps, which wastes evaluations and accuracy.

Measurements behind it
----------------------
solve_ivp, rtol 1e-8, atol 1e-10; counts are properties of the problem, times of two shared
cores (other jobs running: a factor 1.5 either way), so compare within a row.

With the 0.1 right-hand side (39 µs a call on the PUMA), evaluations and time:

==================================  ===================  ==================  =================
run                                 DOP853               Radau               LSODA
==================================  ===================  ==================  =================
UR5, 5 s (ρ 256, ω 256 1/s)         14.5k, 0.7 s         130k, 10.2 s        17.8k, 1.2 s
PUMA Example 2, 10 s (ρ = ω 5064)   166k, 7.5 s          112k, 8.5 s         160k, 7.2 s
==================================  ===================  ==================  =================

With the present right-hand side (about 11 µs, tabulated time terms):

==================================  ===================  ==================  =================
run                                 DOP853               Radau               LSODA
==================================  ===================  ==================  =================
PUMA Example 2, 10 s                179k; capped 130k,   111k, 6.3-7.9 s     160k, 7.8-9.2 s
                                    2.8 s
Example 1, P1 = 1, 10 s (ρ 100)     10.4k, 0.45 s        13.0k, 0.9 s        3.3k, 0.4 s
pendulum, k1 = 1e5, 2 s (ρ 1e5,     376k, 13 s           10.3k, 0.7 s        2.2k, 0.1 s
ω 72)
pendulum, K = 1e7, 1 s (ρ = ω       280k, 6.9 s          692k, 42 s          128k, 4.1 s
2.3e4)
PUMA open loop on the reference,    36k, 0.85 s          2.0k, 0.17 s        35k, 1.6 s
2 s (modes never excited)
==================================  ===================  ==================  =================

On 2 s of Example 2, the step cap h ρ ≤ c against the uncapped run: c = 3, 4, 5, 5.5, 6, 6.5 take
42.5k, 34.5k, 29.7k, 29.2k, 29.2k, 35.3k evaluations (uncapped 41.6k), and the final state
differs from an rtol 1e-11 run by 7e-11 up to c = 5.5, 1.5e-10 at 6, 2.1e-8 uncapped.
The last row is the rule's blind spot: it cannot know that the fast modes will stay unexcited.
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
    "EXPLICIT_TOLERANCE_FACTOR",
    "choose_method",
    "spectrum_summary",
]

#: The methods :func:`flexobs.simulate` accepts, besides "auto".
METHODS = ("RK23", "RK45", "DOP853", "Radau", "BDF", "LSODA")
#: Those that take the analytical Jacobian.
IMPLICIT_METHODS = ("Radau", "BDF", "LSODA")
#: ρ t_final below which an explicit method is used whatever the spectrum: about 2.4 ρ t_final
#: = 48k DOP853 evaluations at most, under a second.
EXPLICIT_BUDGET = 2.0e4
#: h ρ below which DOP853 is kept, inside its stability boundary: at the boundary its step
#: controller alternates accepted and rejected steps, which costs evaluations and accuracy.
STABILITY_STEP = 5.0
#: Factor on rtol and atol when "auto" picks DOP853. At equal tolerances its global error is
#: larger than Radau's where the steps are set by accuracy rather than stability. Measured on the
#: UR5 (K = 1000 N·m/rad, rotor inertia 0.5 kg·m², paper gains, sigmoid of 0.5 rad on joints 2
#: and 3, tracking controller) with a 0.2 rad/s link-velocity estimation error, final state
#: against a DOP853 run at rtol 1e-12: over 3 s, Radau at rtol 1e-8 errs by 2.0e-8, DOP853 by
#: 8.7e-7 at rtol 1e-8, 1.1e-7 at 1e-9 and 1.2e-8 at 1e-10; over 5 s, 4.6e-7 against 1.0e-5,
#: 6.1e-7 and 3.2e-8 (with 14.6k, 18.5k and 23.6k evaluations, Radau 130k). On Example 2 (steps
#: set by stability) the factor costs 24 % more evaluations (129k to 160k).
EXPLICIT_TOLERANCE_FACTOR = 0.01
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
        The closed loop, whose analytical :meth:`flexobs.ClosedLoop.jacobian` is used.
    s0 : numpy.ndarray, shape (8 n,)
        Initial ODE state, plant then observer [rad, rad/s, rad, rad/s, rad, rad/s, rad, rad/s].
    t_final : float
        Span [s].

    Returns
    -------
    (str, str, float or None)
        The method, a one-line reason (kept in ``result.stats``), and for an automatically
        chosen DOP853 the step cap :data:`STABILITY_STEP` / ρ [s] (None otherwise). An
        automatically chosen DOP853 also runs at :data:`EXPLICIT_TOLERANCE_FACTOR` times the
        requested rtol and atol (:func:`flexobs.simulate` applies it), so that its accuracy is
        close to Radau's at the requested ones.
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
    reason += (
        ": not stiff enough for an implicit method to gain; rtol and atol times "
        f"{EXPLICIT_TOLERANCE_FACTOR:g}"
    )
    if cap is not None:
        reason += f"; steps capped at {STABILITY_STEP:g} / rho = {cap:.4g} s"
    return "DOP853", reason, cap


def spectrum_summary(loop, s0: np.ndarray) -> tuple[float, float]:
    """(ρ, ω): the spectral radius of the closed-loop Jacobian at t = 0 and its fastest
    oscillatory eigenvalue (|Im λ| ≥ |Re λ|) [1/s].

    Parameters
    ----------
    loop : ClosedLoop
        The closed loop, whose analytical :meth:`flexobs.ClosedLoop.jacobian` is used.
    s0 : numpy.ndarray, shape (8 n,)
        ODE state, plant then observer [rad, rad/s, rad, rad/s, rad, rad/s, rad, rad/s].
    """
    eigenvalues = np.linalg.eigvals(loop.jacobian(0.0, np.asarray(s0, dtype=float)))
    magnitude = np.abs(eigenvalues)
    oscillatory = np.abs(eigenvalues.imag) >= np.abs(eigenvalues.real)
    oscillation = float(np.max(magnitude[oscillatory])) if np.any(oscillatory) else 0.0
    return float(np.max(magnitude)), oscillation
