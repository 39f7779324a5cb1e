"""The elastic-joint robot of model (1): Pinocchio rigid links plus an elastic layer.

    B1(q1) q1'' + C1(q1, q1') q1' + K (q1 - q2) + h(q1) = 0      (1), links
    B3 q2''     - K (q1 - q2)                          = u       (1), motor rotors

The rigid links come from a Pinocchio model with zero armature, so that B1 is the mass matrix
of the links alone; the rotor inertia lives in B3.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import pinocchio as pin

from .._validate import as_vector, min_eigenvalue
from ..errors import ArgumentError, ArgumentTypeError, ModelError, ParameterError, ShapeError
from .elastic_params import (
    check_joint_coverage,
    elastic_parameters_path,
    missing_quantities,
    per_joint_vector,
    read_elastic_parameters,
    stiffness_matrix,
)
from .urdf_loading import load_urdf

__all__ = ["ElasticRobot"]

_REVOLUTE = ("JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned")
_PRISMATIC = ("JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned")


class ElasticRobot:
    """A robot with elastic joints, model (1) of the paper.

    Parameters
    ----------
    model : pinocchio.Model
        Rigid-link model with only 1-DOF revolute or prismatic joints. It is copied, and the
        copy's armature and rotor parameters are set to zero so that none of them leaks into B1.
    stiffness : float, sequence, mapping or array of shape (n, n)
        Joint stiffness K [N·m/rad] (revolute) or [N/m] (prismatic): a scalar for all joints,
        one value per joint in joint order, a mapping joint name -> value, or a full symmetric
        positive definite matrix.
    rotor_inertia : float, sequence or mapping
        Rotor inertia reflected to the link side, the diagonal of B3 [kg·m²] (revolute) or [kg]
        (prismatic), in the same forms (no matrix).
    name : str, optional
        A name for reports; defaults to the model's name.
    urdf_path : str or pathlib.Path, optional
        The URDF the model came from, kept for drawing the robot.
    source : dict, optional
        How to rebuild the model, see :attr:`source`; by default ``{"kind": "urdf", "path":
        ...}`` when ``urdf_path`` is given, else ``{"kind": "model"}``.

    Attributes
    ----------
    model : pinocchio.Model
        The rigid-link model.
    nv : int
        Number of joints n.
    joint_names : tuple of str
        Joint names, in the order of q1.
    K : numpy.ndarray
        Stiffness matrix, shape (n, n).
    B3 : numpy.ndarray
        Rotor inertia matrix (diagonal), shape (n, n).
    rotor_inertia : numpy.ndarray
        Diagonal of B3, shape (n,).
    joint_types : tuple of str
        ``"revolute"`` or ``"prismatic"`` per joint.
    source : dict
        How to rebuild the robot (:attr:`source`); :meth:`describe` records it.
    """

    def __init__(
        self,
        model: pin.Model,
        stiffness,
        rotor_inertia,
        *,
        name: str | None = None,
        urdf_path: str | Path | None = None,
        source: dict | None = None,
    ) -> None:
        if not isinstance(model, pin.Model):
            raise ModelError(f"model must be a pinocchio.Model, got {type(model).__name__}")
        joint_types = _check_joints(model)
        self.model = pin.Model(model)
        self.model.armature[:] = 0.0
        self.model.rotorInertia[:] = 0.0
        self.model.rotorGearRatio[:] = 0.0
        self.nv = int(self.model.nv)
        self.joint_names = tuple(self.model.names[1:])
        self.joint_types = joint_types
        self.name = name or self.model.name or "robot"
        self.urdf_path = None if urdf_path is None else Path(urdf_path)
        self._source = _check_source(source, self.urdf_path)
        self.K = stiffness_matrix(stiffness, self.joint_names)
        self.rotor_inertia = per_joint_vector(
            rotor_inertia, self.joint_names, "rotor_inertia", "kg·m² or kg"
        )
        self.B3 = np.diag(self.rotor_inertia)
        self._B3_inv = 1.0 / self.rotor_inertia
        self._data = self.model.createData()
        self._zero = np.zeros(self.nv)
        self._spring = np.zeros(self.nv)
        _check_mass_matrix(self.model, self._data)

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_urdf(
        cls,
        path: str | Path,
        stiffness=None,
        rotor_inertia=None,
        *,
        parameters_file: str | Path | None = None,
        name: str | None = None,
        source: dict | None = None,
    ) -> ElasticRobot:
        """Load a robot from a URDF file.

        Parameters
        ----------
        path : str or pathlib.Path
            The URDF file.
        stiffness, rotor_inertia : optional
            As for :class:`ElasticRobot`. Either one left out is read from the elastic-parameters
            file.
        parameters_file : str or pathlib.Path, optional
            The elastic-parameters TOML file; by default ``<stem>.elastic.toml`` beside the URDF.
        name : str, optional
            A name for reports; defaults to the URDF's robot name.
        source : dict, optional
            See :attr:`source`; by default ``{"kind": "urdf", "path": <absolute path>}``.

        Raises
        ------
        URDFError, ModelError
            If the URDF is missing, malformed, or has a joint flexobs cannot model.
        ParameterError
            If a stiffness or rotor inertia is missing, names an unknown joint, or is not
            positive and finite.
        """
        loaded = load_urdf(path)
        if stiffness is None or rotor_inertia is None:
            file = Path(parameters_file) if parameters_file else elastic_parameters_path(path)
            if not file.is_file():
                missing = missing_quantities(stiffness, rotor_inertia)
                raise ParameterError(
                    f"no {' and no '.join(missing)} given for {str(path)!r} and no "
                    f"elastic-parameters file {str(file)!r}"
                )
            parameters = read_elastic_parameters(file)
            if stiffness is None:
                stiffness = _complete(parameters.stiffness, "stiffness", file, loaded.model)
            if rotor_inertia is None:
                rotor_inertia = _complete(
                    parameters.rotor_inertia, "rotor_inertia", file, loaded.model
                )
        return cls(
            loaded.model,
            stiffness,
            rotor_inertia,
            name=name or loaded.robot_name,
            urdf_path=loaded.path,
            source=source,
        )

    # ------------------------------------------------------------------ rigid-link terms
    def B1(self, q1) -> np.ndarray:
        """Link mass matrix B1(q1) by CRBA, shape (n, n) [kg·m²]; armature zero.

        Parameters
        ----------
        q1 : array_like, shape (n,)
            Link positions [rad].
        """
        q1 = as_vector(q1, self.nv, "q1")
        matrix = pin.crba(self.model, self._data, q1)
        return np.triu(matrix) + np.triu(matrix, 1).T

    def C1(self, q1, v) -> np.ndarray:
        """Coriolis matrix C1(q1, v) with B1' - 2 C1 skew-symmetric, shape (n, n) [kg·m²/s].

        Parameters
        ----------
        q1 : array_like, shape (n,)
            Link positions [rad].
        v : array_like, shape (n,)
            Link velocities q1' [rad/s].
        """
        q1 = as_vector(q1, self.nv, "q1")
        v = as_vector(v, self.nv, "v")
        return pin.computeCoriolisMatrix(self.model, self._data, q1, v).copy()

    def coriolis(self, q1, v) -> np.ndarray:
        """Coriolis and centrifugal torques C1(q1, v) v, shape (n,) [N·m].

        Parameters
        ----------
        q1 : array_like, shape (n,)
            Link positions [rad].
        v : array_like, shape (n,)
            Link velocities q1' [rad/s].
        """
        q1 = as_vector(q1, self.nv, "q1")
        v = as_vector(v, self.nv, "v")
        return pin.nonLinearEffects(self.model, self._data, q1, v) - pin.computeGeneralizedGravity(
            self.model, self._data, q1
        )

    def h(self, q1) -> np.ndarray:
        """Gravity torques h(q1), the torque that holds the links still, shape (n,) [N·m].

        Parameters
        ----------
        q1 : array_like, shape (n,)
            Link positions [rad].
        """
        q1 = as_vector(q1, self.nv, "q1")
        return pin.computeGeneralizedGravity(self.model, self._data, q1).copy()

    def rest_state(self, q1) -> tuple[np.ndarray, np.ndarray]:
        """The robot at rest at link positions ``q1``: the springs hold the links against gravity.

        Parameters
        ----------
        q1 : array_like, shape (n,)
            Link positions to hold [rad].

        Returns
        -------
        state : numpy.ndarray, shape (4, n)
            (q1, 0, q2, 0) with q2 = q1 + K⁻¹ h(q1), so that K (q1 - q2) + h(q1) = 0 [rad, rad/s].
        u : numpy.ndarray, shape (n,)
            The motor torque that holds the motors there, K (q2 - q1) = h(q1) [N·m or N].
        """
        q1 = as_vector(q1, self.nv, "q1")
        u = self.h(q1)
        state = np.zeros((4, self.nv))
        state[0] = q1
        state[2] = q1 + np.linalg.solve(self.K, u)
        return state, u

    def rnea(self, q1, v, a) -> np.ndarray:
        """Rigid inverse dynamics B1 a + C1 v + h, shape (n,) [N·m].

        Parameters
        ----------
        q1 : array_like, shape (n,)
            Link positions [rad].
        v : array_like, shape (n,)
            Link velocities q1' [rad/s].
        a : array_like, shape (n,)
            Link accelerations q1'' [rad/s²].
        """
        q1 = as_vector(q1, self.nv, "q1")
        v = as_vector(v, self.nv, "v")
        a = as_vector(a, self.nv, "a")
        return pin.rnea(self.model, self._data, q1, v, a).copy()

    def fd(self, q1, v, tau) -> np.ndarray:
        """Rigid forward dynamics FD = B1⁻¹ (tau - C1 v - h) by ABA, shape (n,) [rad/s²].

        Parameters
        ----------
        q1 : array_like, shape (n,)
            Link positions [rad].
        v : array_like, shape (n,)
            Link velocities q1' [rad/s].
        tau : array_like, shape (n,)
            Joint torques on the links [N·m].
        """
        q1 = as_vector(q1, self.nv, "q1")
        v = as_vector(v, self.nv, "v")
        tau = as_vector(tau, self.nv, "tau")
        return pin.aba(self.model, self._data, q1, v, tau).copy()

    # ------------------------------------------------------------------ model (1)
    def plant_derivative(self, state, u, out: np.ndarray | None = None) -> np.ndarray:
        """State derivative of model (1).

        Parameters
        ----------
        state : array_like, shape (4 n,)
            (q1, q1', q2, q2') stacked [rad, rad/s, rad, rad/s].
        u : array_like, shape (n,)
            Motor torques on the link side [N·m].
        out : numpy.ndarray, shape (4 n,), optional
            Where to write the result [rad/s, rad/s², rad/s, rad/s²].

        Returns
        -------
        numpy.ndarray, shape (4 n,)
            (q1', q1'', q2', q2'') [rad/s, rad/s², rad/s, rad/s²].
        """
        state = as_vector(state, 4 * self.nv, "state")
        u = as_vector(u, self.nv, "u")
        if out is None:
            out = np.empty(4 * self.nv)
        elif not isinstance(out, np.ndarray) or out.shape != (4 * self.nv,) or out.dtype != float:
            raise ShapeError(f"out has shape {np.shape(out)}, expected ({4 * self.nv},) of float64")
        return self.plant_derivative_unchecked(state, u, out)

    def plant_derivative_unchecked(self, state, u, out: np.ndarray) -> np.ndarray:
        """:meth:`plant_derivative` without input checks, for ODE right-hand sides.

        Parameters
        ----------
        state : numpy.ndarray, shape (4 n,)
            (q1, q1', q2, q2') stacked [rad, rad/s, rad, rad/s].
        u : numpy.ndarray, shape (n,)
            Motor torques on the link side [N·m].
        out : numpy.ndarray, shape (4 n,)
            Where to write (q1', q1'', q2', q2'') [rad/s, rad/s², rad/s, rad/s²].
        """
        n = self.nv
        q1 = state[:n]
        q2 = state[2 * n : 3 * n]
        np.subtract(q1, q2, out=self._spring)
        spring = self.K @ self._spring  # K (q1 - q2)
        out[:n] = state[n : 2 * n]
        # (1), links: q1'' = FD(q1, q1', -K (q1 - q2)), by ABA
        out[n : 2 * n] = pin.aba(self.model, self._data, q1, state[n : 2 * n], -spring)
        out[2 * n : 3 * n] = state[3 * n :]
        # (1), rotors: q2'' = B3⁻¹ (u + K (q1 - q2))
        np.add(u, spring, out=out[3 * n :])
        out[3 * n :] *= self._B3_inv
        return out

    def plant_jacobian(self, state, u) -> np.ndarray:
        """Jacobian of :meth:`plant_derivative` with respect to (state, u), shape (4 n, 5 n).

        Uses Pinocchio's analytical ABA derivatives; for implicit integrators.

        Parameters
        ----------
        state : array_like, shape (4 n,)
            (q1, q1', q2, q2') stacked [rad, rad/s, rad, rad/s].
        u : array_like, shape (n,)
            Motor torques on the link side [N·m].
        """
        n = self.nv
        q1 = state[:n]
        q2 = state[2 * n : 3 * n]
        jacobian = np.zeros((4 * n, 5 * n))
        identity = np.eye(n)
        ddq_dq, ddq_dv, ddq_dtau = pin.computeABADerivatives(
            self.model, self._data, q1, state[n : 2 * n], -self.K @ (q1 - q2)
        )
        minv_K = ddq_dtau @ self.K
        jacobian[:n, n : 2 * n] = identity
        jacobian[n : 2 * n, :n] = ddq_dq - minv_K
        jacobian[n : 2 * n, n : 2 * n] = ddq_dv
        jacobian[n : 2 * n, 2 * n : 3 * n] = minv_K
        jacobian[2 * n : 3 * n, 3 * n : 4 * n] = identity
        B3_inv_K = self._B3_inv[:, None] * self.K
        jacobian[3 * n : 4 * n, :n] = B3_inv_K
        jacobian[3 * n : 4 * n, 2 * n : 3 * n] = -B3_inv_K
        jacobian[3 * n : 4 * n, 4 * n :] = np.diag(self._B3_inv)
        return jacobian

    # ------------------------------------------------------------------ description
    @property
    def lower_limits(self) -> np.ndarray:
        """Lower joint limits, shape (n,) [rad] or [m]; -inf where unbounded."""
        return self.model.lowerPositionLimit.copy()

    @property
    def upper_limits(self) -> np.ndarray:
        """Upper joint limits, shape (n,) [rad] or [m]; +inf where unbounded."""
        return self.model.upperPositionLimit.copy()

    @property
    def source(self) -> dict:
        """How to rebuild this robot, a new JSON-serialisable dict on every access.

        One of ``{"kind": "bundled", "name": ...}`` (a model shipped with flexobs),
        ``{"kind": "example-robot-data", "name": ...}``, ``{"kind": "urdf", "path": <absolute
        path>}``, or ``{"kind": "model"}`` for a robot built from a ``pinocchio.Model`` in memory,
        which cannot be rebuilt from a description.
        """
        return dict(self._source)

    def fingerprint(self) -> str:
        """A short hash of everything that defines the dynamics: kinematics, inertias, K, B3."""
        digest = self._rigid_digest()
        digest.update(self.K.tobytes())
        digest.update(self.rotor_inertia.tobytes())
        return digest.hexdigest()[:16]

    def rigid_fingerprint(self) -> str:
        """A short hash of the rigid links alone: joints, kinematics, inertias, gravity."""
        return self._rigid_digest().hexdigest()[:16]

    def _rigid_digest(self):
        digest = hashlib.sha256()
        digest.update(",".join(self.joint_names).encode())
        digest.update(",".join(self.joint_types).encode())
        for index in range(1, self.model.njoints):
            digest.update(np.asarray(self.model.jointPlacements[index].homogeneous).tobytes())
            digest.update(np.asarray(self.model.inertias[index].toDynamicParameters()).tobytes())
            digest.update(np.asarray(self.model.joints[index].shortname().encode()))
            axis = getattr(self.model.joints[index].extract(), "axis", None)
            if axis is not None:  # RevoluteUnaligned / PrismaticUnaligned
                digest.update(np.asarray(axis, dtype=float).tobytes())
        digest.update(np.asarray(self.model.parents, dtype=np.int64).tobytes())
        digest.update(np.asarray(self.model.gravity.linear).tobytes())
        return digest

    def describe(self) -> dict:
        """What the robot is and how to rebuild it, JSON-serialisable.

        Returns
        -------
        dict
            ``name``; ``source`` (see :attr:`source`); ``joint_names`` and ``joint_types``
            (``"revolute"`` or ``"prismatic"``), in the order of q1; ``stiffness``, the full
            matrix K as nested lists, shape (n, n) [N·m/rad] between revolute joints, [N/m]
            between prismatic ones; ``rotor_inertia``, the diagonal of B3, shape (n,) [kg·m²]
            or [kg]; ``fingerprint`` (:meth:`fingerprint`) and ``rigid_fingerprint``
            (:meth:`rigid_fingerprint`).

        :func:`flexobs.model.registry.robot_from_description` rebuilds the robot from it, and
        :meth:`differences` compares a robot with it.
        """
        return {
            "name": self.name,
            "source": self.source,
            "joint_names": list(self.joint_names),
            "joint_types": list(self.joint_types),
            "stiffness": self.K.tolist(),
            "rotor_inertia": self.rotor_inertia.tolist(),
            "fingerprint": self.fingerprint(),
            "rigid_fingerprint": self.rigid_fingerprint(),
        }

    def differences(self, description: dict, *, label: str = "the description") -> list[str]:
        """How this robot differs from a description made by :meth:`describe`.

        Parameters
        ----------
        description : dict
            A robot description, for instance :attr:`flexobs.SimulationResult.robot`. Descriptions
            from older files may hold only ``name``, ``fingerprint`` and ``joint_names``; what
            is missing is not compared, and the fingerprint decides.
        label : str
            What the description is called in the lines, ``"the result"`` for instance.

        Returns
        -------
        list of str
            One readable line per difference (joint names and types, each joint's stiffness
            and rotor inertia with both values and their units, coupling entries of K, and the
            rigid links through their fingerprint when nothing more precise differs); empty
            when the robot matches the description.
        """
        if not isinstance(description, dict):
            raise ArgumentTypeError(
                f"description must be a dict made by ElasticRobot.describe(), got "
                f"{type(description).__name__}"
            )
        lines: list[str] = []
        names = description.get("joint_names")
        if names is not None and list(names) != list(self.joint_names):
            if len(names) != self.nv:
                return [
                    f"number of joints: {self.nv} for this robot {list(self.joint_names)}, "
                    f"{len(names)} in {label} {list(names)}"
                ]
            for i, (here, there) in enumerate(zip(self.joint_names, names, strict=True)):
                if here != there:
                    lines.append(
                        f"joint {i + 1}: named {here!r} for this robot, {there!r} in {label}"
                    )
        types = description.get("joint_types")
        if types is not None and len(types) == self.nv:
            for i, (here, there) in enumerate(zip(self.joint_types, types, strict=True)):
                if here != there:
                    lines.append(
                        f"joint {self.joint_names[i]!r}: {here} for this robot, {there} in {label}"
                    )
        lines += self._elastic_differences(description, label)
        compared_elastic = "stiffness" in description and "rotor_inertia" in description
        if not lines:
            rigid = description.get("rigid_fingerprint")
            if rigid is not None and rigid != self.rigid_fingerprint():
                lines.append(
                    "the links' kinematics or inertias (or gravity) differ: rigid-body "
                    f"fingerprint {self.rigid_fingerprint()} for this robot, {rigid} in {label}"
                )
            elif description.get("fingerprint") not in (None, self.fingerprint()):
                what = (
                    "the dynamics differ"
                    if compared_elastic
                    else "the kinematics, inertias, stiffness or rotor inertia differ "
                    f"({label} holds no elastic parameters to compare)"
                )
                lines.append(
                    f"{what}: fingerprint {self.fingerprint()} for this robot, "
                    f"{description['fingerprint']} in {label}"
                )
        return lines

    def _elastic_differences(self, description: dict, label: str) -> list[str]:
        """Lines for each entry of K and B3 that differs from the description's."""
        lines = []
        stiffness = description.get("stiffness")
        if stiffness is not None:
            K = _matrix_or_none(stiffness, self.nv)
            if K is None:
                lines.append(
                    f"stiffness: {label}'s has shape {np.shape(stiffness)}, "
                    f"expected ({self.nv}, {self.nv})"
                )
            else:
                for i in range(self.nv):
                    for j in range(i, self.nv):  # K is symmetric: each coupling once
                        if K[i, j] == self.K[i, j]:
                            continue
                        unit = _stiffness_unit(self.joint_types[i], self.joint_types[j])
                        what = (
                            f"joint {self.joint_names[i]!r} stiffness"
                            if i == j
                            else f"stiffness coupling K[{self.joint_names[i]!r}, "
                            f"{self.joint_names[j]!r}]"
                        )
                        lines.append(f"{what}: {_pair(self.K[i, j], K[i, j], unit)} in {label}")
        inertia = description.get("rotor_inertia")
        if inertia is not None:
            try:
                B3 = np.asarray(inertia, dtype=float)
            except (TypeError, ValueError):
                B3 = None
            if B3 is None or B3.shape != (self.nv,):
                lines.append(
                    f"rotor inertia: {label}'s has shape {np.shape(inertia)}, expected ({self.nv},)"
                )
            else:
                for i in range(self.nv):
                    if B3[i] != self.rotor_inertia[i]:
                        unit = "kg·m²" if self.joint_types[i] == "revolute" else "kg"
                        lines.append(
                            f"joint {self.joint_names[i]!r} rotor inertia: "
                            f"{_pair(self.rotor_inertia[i], B3[i], unit)} in {label}"
                        )
        return lines

    def table(self) -> str:
        """A text table of the joints: type, limits, stiffness and rotor inertia, with units."""
        lines = [
            f"robot {self.name!r}: {self.nv} elastic joints, fingerprint {self.fingerprint()}",
            f"source: {_source_text(self._source)}",
            f"{'joint':<24} {'type':<10} {'lower':>10} {'upper':>10} "
            f"{'stiffness':>12} {'rotor inertia':>14}",
        ]
        for i, joint in enumerate(self.joint_names):
            revolute = self.joint_types[i] == "revolute"
            units = ("rad", "N·m/rad", "kg·m²") if revolute else ("m", "N/m", "kg")
            lines.append(
                f"{joint:<24} {self.joint_types[i]:<10} "
                f"{self.model.lowerPositionLimit[i]:>10.4g} "
                f"{self.model.upperPositionLimit[i]:>10.4g} "
                f"{self.K[i, i]:>12.5g} {self.rotor_inertia[i]:>14.5g}"
                f"   [{units[0]}, {units[1]}, {units[2]}]"
            )
        off_diagonal = self.K - np.diag(np.diag(self.K))
        if np.any(off_diagonal):
            lines.append("stiffness matrix K has off-diagonal coupling terms:")
            for i in range(self.nv):
                for j in range(i + 1, self.nv):
                    if off_diagonal[i, j]:
                        unit = _stiffness_unit(self.joint_types[i], self.joint_types[j])
                        lines.append(
                            f"  K[{self.joint_names[i]}, {self.joint_names[j]}] = "
                            f"{self.K[i, j]:.5g} {unit}"
                        )
        return "\n".join(lines)

    def __repr__(self) -> str:
        return f"ElasticRobot(name={self.name!r}, nv={self.nv})"


def _check_joints(model: pin.Model) -> tuple[str, ...]:
    """Joint types ('revolute' or 'prismatic'), or ModelError for any other joint."""
    types = []
    refused = []
    for index in range(1, model.njoints):
        shortname = model.joints[index].shortname()
        if shortname in _REVOLUTE:
            types.append("revolute")
        elif shortname in _PRISMATIC:
            types.append("prismatic")
        else:
            refused.append(f"{model.names[index]!r} ({shortname})")
    if refused:
        raise ModelError(
            f"model {model.name!r} has joints flexobs cannot model: {', '.join(refused)}; "
            "only 1-DOF revolute and prismatic joints are supported (no floating, planar, "
            "spherical or continuous (cos, sin) joints)"
        )
    if model.nq != model.nv or model.nv == 0:
        raise ModelError(
            f"model {model.name!r} has nq={model.nq}, nv={model.nv}; expected nq == nv >= 1"
        )
    return tuple(types)


def _complete(values: dict, quantity: str, file: Path, model: pin.Model) -> dict:
    """Check that a parameters file covers exactly the model's joints."""
    check_joint_coverage(
        values, list(model.names[1:]), repr(str(file)), f"gives no {quantity} for joints"
    )
    return values


def _check_mass_matrix(model: pin.Model, data: pin.Data) -> None:
    """ModelError unless B1 at the neutral configuration is finite and positive definite."""
    matrix = pin.crba(model, data, pin.neutral(model))
    matrix = np.triu(matrix) + np.triu(matrix, 1).T
    scale = max(1.0, float(np.max(np.abs(matrix)))) if np.all(np.isfinite(matrix)) else 1.0
    smallest = min_eigenvalue(matrix) if np.all(np.isfinite(matrix)) else float("nan")
    if not smallest > 1e-12 * scale:
        raise ModelError(
            f"model {model.name!r}: the link mass matrix B1 at q = 0 is not positive definite "
            f"(smallest eigenvalue {smallest:.3g}); check the masses, inertias and joint axes "
            f"(diagonal {np.diag(matrix)})"
        )


_SOURCE_KEYS = {
    "bundled": ("name",),
    "example-robot-data": ("name",),
    "urdf": ("path",),
    "model": (),
}


def _check_source(source, urdf_path: Path | None) -> dict:
    """The validated source dict, or the default one for ``urdf_path``."""
    if source is None:
        if urdf_path is None:
            return {"kind": "model"}
        return {"kind": "urdf", "path": str(Path(urdf_path).resolve())}
    if not isinstance(source, dict):
        raise ArgumentTypeError(f"source must be a dict, got {type(source).__name__}")
    kind = source.get("kind")
    if kind not in _SOURCE_KEYS:
        raise ArgumentError(
            f"source kind must be one of {list(_SOURCE_KEYS)}, got {kind!r} in {source!r}"
        )
    expected = {"kind", *_SOURCE_KEYS[kind]}
    if set(source) != expected or not all(isinstance(source[key], str) for key in expected):
        raise ArgumentError(
            f"a {kind!r} source has the string keys {sorted(expected)}, got {source!r}"
        )
    if kind == "urdf":
        return {"kind": "urdf", "path": str(Path(source["path"]).resolve())}
    return dict(source)


def _source_text(source: dict) -> str:
    if source["kind"] == "urdf":
        return f"URDF file {source['path']}"
    if source["kind"] == "model":
        return "a pinocchio.Model in memory"
    return f"{source['kind']} model {source['name']!r}"


def _stiffness_unit(row_type: str, column_type: str) -> str:
    """Unit of K[i, j]: the generalised force of joint i per deflection of joint j."""
    force = "N·m" if row_type == "revolute" else "N"
    deflection = "rad" if column_type == "revolute" else "m"
    return f"{force}/{deflection}"


def _pair(here: float, there: float, unit: str) -> str:
    """``'a unit for this robot, b unit'``, with digits enough to tell different values apart."""
    for digits in (6, 10, 17):
        a, b = f"{here:.{digits}g}", f"{there:.{digits}g}"
        if a != b:
            break
    return f"{a} {unit} for this robot, {b} {unit}"


def _matrix_or_none(value, n: int) -> np.ndarray | None:
    try:
        matrix = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        return None
    return matrix if matrix.shape == (n, n) else None
