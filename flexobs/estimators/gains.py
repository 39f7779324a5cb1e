"""Observer gains: the free design choices and the matrices conditions (17) derive from them.

The free choices are k1, k2 > 0, symmetric positive definite P1, P3, P4, and H11, H31, H32.
Conditions (17), in the general form of the reading notes (with the transposes the paper
drops, right for non-diagonal, non-commuting matrices), give the rest:

    H21 = P1,   H12 = -P1⁻¹ H31ᵀ P3,   H22 = K,   H41 = 0,   H42 = P4⁻¹ P3 - B3⁻¹ K

and (22) asks Q1 = H11ᵀ P1 + P1 H11 and Q2 = H32ᵀ P3 + P3 H32 to be positive definite.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validate import as_number, check_spd, min_eigenvalue
from ..errors import GainError, ShapeError

__all__ = ["ObserverGains", "ObserverMatrices", "EXAMPLE2_CASES", "check_example2_case"]

#: (p1, p2, p3, p4) of Example 2, cases 1-3.
EXAMPLE2_CASES = {
    1: (170.0, 50.0, 30.0, 25.0),
    2: (350.0, 100.0, 60.0, 50.0),
    3: (700.0, 200.0, 120.0, 100.0),
}

_MATRIX_NAMES = ("P1", "P3", "P4", "H11", "H31", "H32")


def check_example2_case(case) -> int:
    """``case`` as an int if it names a case of Example 2 (1, 2 or 3).

    Parameters
    ----------
    case : int
        Case number of Example 2 [-].

    Raises
    ------
    flexobs.GainError
        For any other value.
    """
    if isinstance(case, bool) or case not in EXAMPLE2_CASES:
        raise GainError(f"Example 2 case must be one of {list(EXAMPLE2_CASES)}, got {case!r}")
    return int(case)


@dataclass(frozen=True)
class ObserverMatrices:
    """Every matrix of observer (10) for one robot, shape (n, n) each.

    ``H21t``, ``H41t`` and ``H42t`` stand for the paper's H̃21 (without its k1 B1(y1) H11 part,
    which depends on y1 and is applied inside (10.2)), H̃41 and H̃42.

    The units follow from (10) and V0 (13), whose every term is an energy [J]: e1, e3 are
    positions [rad] and the rows of ξ' are [rad/s, rad/s², rad/s, rad/s²].

    Attributes
    ----------
    k1, k2 : float
        Velocity gains of (9) [1/s].
    P1, P3 : numpy.ndarray, shape (n, n)
        Weights of V0 (13) on the position errors x̃1, x̃3 [N·m/rad].
    P4 : numpy.ndarray, shape (n, n)
        Weight of V0 (13) on the motor velocity error x̃4 [kg·m²].
    H11, H12 : numpy.ndarray, shape (n, n)
        Injection gains of e1 and e3 into ξ1' (10.1) [1/s].
    H21, H22 : numpy.ndarray, shape (n, n)
        Injection gains of e1 and e3 into the torque of (10.2), H21 = P1 and H22 = K (17)
        [N·m/rad].
    H31, H32 : numpy.ndarray, shape (n, n)
        Injection gains of e1 and e3 into ξ3' (10.3) [1/s].
    H41, H42 : numpy.ndarray, shape (n, n)
        Injection gains of e1 and e3 into ξ4' (10.4), H41 = 0 (17) [1/s²].
    Q1, Q2 : numpy.ndarray, shape (n, n)
        H11ᵀ P1 + P1 H11 and H32ᵀ P3 + P3 H32 of (22) [N·m/(rad·s)].
    """

    k1: float
    k2: float
    P1: np.ndarray
    P3: np.ndarray
    P4: np.ndarray
    H11: np.ndarray
    H12: np.ndarray
    H21: np.ndarray
    H22: np.ndarray
    H31: np.ndarray
    H32: np.ndarray
    H41: np.ndarray
    H42: np.ndarray
    Q1: np.ndarray
    Q2: np.ndarray

    @property
    def H41t(self) -> np.ndarray:
        """H̃41 = H41 + k2 H31."""
        return self.H41 + self.k2 * self.H31

    @property
    def H42t(self) -> np.ndarray:
        """H̃42 = H42 + k2 H32."""
        return self.H42 + self.k2 * self.H32


@dataclass(frozen=True)
class ObserverGains:
    """The free design parameters of observer (10).

    Each matrix may be given as a scalar (times the identity), a vector (a diagonal matrix) or
    a full (n, n) array; ``n`` is fixed when the gains meet a robot (:meth:`matrices`).

    Parameters
    ----------
    k1 : float
        Link velocity gain of (9) [1/s]; the region of attraction grows with it (21).
    k2 : float
        Motor velocity gain of (9) [1/s].
    P1, P3, P4 : float, array_like
        Symmetric positive definite weights of V0 (13): P1 and P3 on the position errors
        [N·m/rad], P4 on the motor velocity error [kg·m²] (every term of V0 is an energy).
    H11, H31, H32 : float, array_like
        Output-injection gains of (10.1) and (10.3) [1/s].
    """

    k1: float
    k2: float
    P1: object = 1.0
    P3: object = 1.0
    P4: object = 1.0
    H11: object = 1.0
    H31: object = 0.0
    H32: object = 1.0

    def __post_init__(self) -> None:
        for name in ("k1", "k2"):
            # ArgumentTypeError for a value that is no number, GainError for a bad number
            as_number(getattr(self, name), name, positive=True, error=GainError)
        for name in _MATRIX_NAMES:
            try:
                value = np.asarray(getattr(self, name), dtype=float)
            except (TypeError, ValueError) as exc:
                raise GainError(
                    f"{name} must be a finite scalar, vector or matrix, got {getattr(self, name)!r}"
                ) from exc
            if value.ndim > 2 or not np.all(np.isfinite(value)):
                raise GainError(f"{name} must be a finite scalar, vector or matrix, got {value!r}")
        # Scalars and vectors can be checked without knowing n.
        sizes = {
            np.asarray(getattr(self, name)).shape[0]
            for name in _MATRIX_NAMES
            if np.ndim(getattr(self, name)) >= 1
        }
        if len(sizes) > 1:
            raise ShapeError(f"gain matrices have different sizes {sorted(sizes)}")
        self.matrices_for_size(sizes.pop() if sizes else 1, check_only=True)

    # ------------------------------------------------------------------ presets
    @classmethod
    def paper(cls, k1: float = 100.0, k2: float = 10.0) -> ObserverGains:
        """The paper's suggested choice (25): H11 = H32 = P1 = P3 = P4 = I, H31 = 0.

        Parameters
        ----------
        k1, k2 : float
            Velocity gains of (9) [1/s].
        """
        return cls(k1=k1, k2=k2)

    @classmethod
    def example1(cls, p1: float) -> ObserverGains:
        """Example 1: k1 = 100, k2 = 10, P3 = P4 = H11 = H32 = 1, H31 = 0, P1 = H21 = ``p1``.

        Parameters
        ----------
        p1 : float
            P1 = H21 [N·m/rad].
        """
        return cls(k1=100.0, k2=10.0, P1=float(p1))

    @classmethod
    def example2(cls, case: int) -> ObserverGains:
        """Example 2, ``case`` 1, 2 or 3: P1 = diag(1, p1, p2, 1, 1, 1), H32 = diag(1, p3, p4,
        1, 1, 1), k1 = 100, k2 = 10, P3 = P4 = H11 = I, H31 = 0.

        Parameters
        ----------
        case : int
            Case number, 1, 2 or 3 [-].
        """
        p1, p2, p3, p4 = EXAMPLE2_CASES[check_example2_case(case)]
        return cls(
            k1=100.0,
            k2=10.0,
            P1=np.array([1.0, p1, p2, 1.0, 1.0, 1.0]),
            H32=np.array([1.0, p3, p4, 1.0, 1.0, 1.0]),
        )

    # ------------------------------------------------------------------ expansion
    def matrix(self, name: str, n: int) -> np.ndarray:
        """The gain ``name`` as an (n, n) array.

        Parameters
        ----------
        name : str
            One of "P1", "P3", "P4", "H11", "H31", "H32".
        n : int
            Number of joints [count].
        """
        value = np.asarray(getattr(self, name), dtype=float)
        if value.ndim == 0:
            return value * np.eye(n)
        if value.ndim == 1:
            if value.shape != (n,):
                raise ShapeError(
                    f"{name} has {value.size} diagonal entries, the robot has {n} joints"
                )
            return np.diag(value)
        if value.shape != (n, n):
            raise ShapeError(f"{name} has shape {value.shape}, expected ({n}, {n})")
        return value.copy()

    def matrices_for_size(self, n: int, check_only: bool = False):
        """Check (22) and positive definiteness for size ``n``; return the expanded matrices.

        Parameters
        ----------
        n : int
            Number of joints [count].
        check_only : bool
            Return None instead of (P1, P3, P4, H11, H31, H32, Q1, Q2).
        """
        P1, P3, P4, H11, H31, H32 = (self.matrix(name, n) for name in _MATRIX_NAMES)
        for name, matrix in (("P1", P1), ("P3", P3), ("P4", P4)):
            check_spd(matrix, name, GainError)
        Q1 = H11.T @ P1 + P1 @ H11  # (22)
        Q2 = H32.T @ P3 + P3 @ H32  # (22)
        for name, Q, parts in (("Q1", Q1, "H11^T P1 + P1 H11"), ("Q2", Q2, "H32^T P3 + P3 H32")):
            smallest = min_eigenvalue(Q)
            if smallest <= 0:
                raise GainError(
                    f"condition (22) violated: {name} = {parts} must be positive definite, its "
                    f"smallest eigenvalue is {smallest:.6g}"
                )
        if check_only:
            return None
        return P1, P3, P4, H11, H31, H32, Q1, Q2

    def matrices(self, K: np.ndarray, B3: np.ndarray) -> ObserverMatrices:
        """All matrices of (10) for a robot with stiffness ``K`` and rotor inertia ``B3``.

        Parameters
        ----------
        K : numpy.ndarray, shape (n, n)
            Joint stiffness [N·m/rad].
        B3 : numpy.ndarray, shape (n, n)
            Rotor inertia [kg·m²].
        """
        n = K.shape[0]
        P1, P3, P4, H11, H31, H32, Q1, Q2 = self.matrices_for_size(n)
        H12 = -np.linalg.solve(P1, H31.T @ P3)  # (17): H12 = -P1⁻¹ H31ᵀ P3
        H42 = np.linalg.solve(P4, P3) - np.linalg.solve(B3, K)  # (17): H42 = P4⁻¹P3 - B3⁻¹K
        return ObserverMatrices(
            k1=float(self.k1),
            k2=float(self.k2),
            P1=P1,
            P3=P3,
            P4=P4,
            H11=H11,
            H12=H12,
            H21=P1.copy(),  # (17)
            H22=K.copy(),  # (17)
            H31=H31,
            H32=H32,
            H41=np.zeros((n, n)),  # (17)
            H42=H42,
            Q1=Q1,
            Q2=Q2,
        )

    def describe(self) -> dict:
        """A JSON-serialisable description."""
        out = {"k1": float(self.k1), "k2": float(self.k2)}
        for name in _MATRIX_NAMES:
            out[name] = np.asarray(getattr(self, name), dtype=float).tolist()
        return out
