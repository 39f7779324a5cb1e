"""Simulation results: what was computed, with what settings, for which robot.

A :class:`SimulationResult` stores the true and estimated states in the paper's error
coordinates (6)-(7),

    x1 = q1 - qd,  x2 = q1' - qd',  x3 = q2,  x4 = q2',

and saves to a single ``.npz`` file that loads back unchanged; :meth:`SimulationResult.to_csv`
writes a flat table for other tools.
"""

from __future__ import annotations

import json
import zipfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import ArgumentError, ArgumentTypeError, ResultFileError

__all__ = ["SimulationResult", "load_result"]

_FORMAT = "flexobs-simulation-result"
# Version 2 adds the robot's description ("robot"); version 1 files still load.
_FORMAT_VERSION = 2
_READABLE_VERSIONS = (1, 2)
_ARRAYS = ("t", "x", "x_hat", "u", "reference", "xi")


@dataclass
class SimulationResult:
    """The outcome of one closed-loop simulation with the observer running alongside.

    Attributes
    ----------
    t : numpy.ndarray, shape (N,)
        Sample times [s].
    x : numpy.ndarray, shape (N, 4, n)
        True state in error coordinates (x1, x2, x3, x4) [rad, rad/s, rad, rad/s].
    x_hat : numpy.ndarray, shape (N, 4, n)
        The observer's estimate (9) of ``x`` [rad, rad/s, rad, rad/s].
    u : numpy.ndarray, shape (N, n)
        Motor torques on the link side [N·m].
    reference : numpy.ndarray, shape (N, 3, n)
        qd, qd', qd'' [rad, rad/s, rad/s²].
    xi : numpy.ndarray, shape (N, 4, n)
        Observer state (ξ1, ξ2, ξ3, ξ4) of (10) [rad, rad/s, rad, rad/s].
    robot_name : str
        Name of the robot simulated.
    robot_fingerprint : str
        :meth:`flexobs.ElasticRobot.fingerprint` of the robot simulated.
    joint_names : tuple of str
        The robot's joints, in state order.
    settings : dict
        Everything the run was configured with (gains, controller, integrator, tolerances,
        initial conditions); JSON-serialisable.
    status : str
        ``"completed"``, or ``"diverged"`` / ``"failed"`` for a run that stopped early, in which
        case the arrays hold what was computed until then.
    message : str
        The integrator's or the divergence check's message.
    stats : dict
        What the run cost and how it was integrated: ``rhs_evaluations``,
        ``jacobian_evaluations``, ``lu_decompositions`` (solve_ivp's nfev, njev, nlu),
        ``method`` and ``method_reason``, the time tables' ``table_windows`` and
        ``table_exact_windows``, and ``wall_time`` [s].
    robot : dict
        The robot's :meth:`flexobs.ElasticRobot.describe`: name, source, joint names and types,
        K and B3, fingerprints; enough for
        :func:`flexobs.model.registry.robot_from_description` to rebuild it. A result of
        flexobs 0.1 (file format 1) holds only ``name``, ``fingerprint`` and ``joint_names``
        here; so does a result built without a description.
    """

    t: np.ndarray
    x: np.ndarray
    x_hat: np.ndarray
    u: np.ndarray
    reference: np.ndarray
    xi: np.ndarray
    robot_name: str
    robot_fingerprint: str
    joint_names: tuple
    settings: dict = field(default_factory=dict)
    status: str = "completed"
    message: str = ""
    stats: dict = field(default_factory=dict)
    robot: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.robot, dict):
            raise ArgumentTypeError(
                f"robot must be a dict made by ElasticRobot.describe(), got "
                f"{type(self.robot).__name__}"
            )
        stated = {
            "name": self.robot_name,
            "fingerprint": self.robot_fingerprint,
            "joint_names": list(self.joint_names),
        }
        for key, value in stated.items():
            if key in self.robot and self.robot[key] != value:
                raise ArgumentError(
                    f"robot[{key!r}] = {self.robot[key]!r} disagrees with the result's "
                    f"{'robot_' + key if key != 'joint_names' else key} = {value!r}"
                )
        self.robot = {**stated, **self.robot}

    # ------------------------------------------------------------------ derived quantities
    @property
    def n(self) -> int:
        """Number of joints."""
        return int(self.x.shape[2])

    @property
    def error(self) -> np.ndarray:
        """Observer error x̃ = x - x̂, shape (N, 4, n)."""
        return self.x - self.x_hat

    def w_squared(self, joint: int) -> np.ndarray:
        """‖w_k‖² = Σ_j x̃_jk² for joint index ``joint`` (0-based), shape (N,) (Figs. 2, 3).

        Parameters
        ----------
        joint : int
            Joint index k, 0-based [index].
        """
        if not 0 <= joint < self.n:
            raise IndexError(f"joint index {joint} out of range for {self.n} joints")
        return np.sum(self.error[:, :, joint] ** 2, axis=1)

    @property
    def error_norm(self) -> np.ndarray:
        """Euclidean norm of the whole observer error ‖x̃(t)‖, shape (N,)."""
        return np.sqrt(np.sum(self.error**2, axis=(1, 2)))

    @property
    def q1(self) -> np.ndarray:
        """True link positions, shape (N, n) [rad]."""
        return self.x[:, 0] + self.reference[:, 0]

    @property
    def q1_dot(self) -> np.ndarray:
        """True link velocities, shape (N, n) [rad/s]."""
        return self.x[:, 1] + self.reference[:, 1]

    @property
    def q2(self) -> np.ndarray:
        """True motor positions, shape (N, n) [rad]."""
        return self.x[:, 2]

    @property
    def q2_dot(self) -> np.ndarray:
        """True motor velocities, shape (N, n) [rad/s]."""
        return self.x[:, 3]

    @property
    def q1_hat(self) -> np.ndarray:
        """Estimated link positions x̂1 + qd, shape (N, n) [rad]."""
        return self.x_hat[:, 0] + self.reference[:, 0]

    @property
    def q1_dot_hat(self) -> np.ndarray:
        """Estimated link velocities x̂2 + qd', shape (N, n) [rad/s]."""
        return self.x_hat[:, 1] + self.reference[:, 1]

    @property
    def q2_hat(self) -> np.ndarray:
        """Estimated motor positions x̂3, shape (N, n) [rad]."""
        return self.x_hat[:, 2]

    @property
    def q2_dot_hat(self) -> np.ndarray:
        """Estimated motor velocities x̂4, shape (N, n) [rad/s]."""
        return self.x_hat[:, 3]

    def error_at(self, time: float) -> float:
        """‖x̃‖ at the sample nearest to ``time`` [s].

        Parameters
        ----------
        time : float
            Time [s].
        """
        return float(self.error_norm[int(np.argmin(np.abs(self.t - time)))])

    # ------------------------------------------------------------------ files
    def save(self, path: str | Path) -> Path:
        """Write the result to an ``.npz`` file (the suffix is added if missing).

        Parameters
        ----------
        path : str or pathlib.Path
            Where to write.
        """
        path = Path(path)
        if path.suffix != ".npz":
            path = path.with_name(path.name + ".npz")
        path.parent.mkdir(parents=True, exist_ok=True)
        meta = {
            "format": _FORMAT,
            "format_version": _FORMAT_VERSION,
            "robot_name": self.robot_name,
            "robot_fingerprint": self.robot_fingerprint,
            "joint_names": list(self.joint_names),
            "settings": self.settings,
            "status": self.status,
            "message": self.message,
            "stats": self.stats,
            "robot": self.robot,
        }
        arrays = {name: np.asarray(getattr(self, name)) for name in _ARRAYS}
        tmp = path.with_name(path.name + ".part")
        with open(tmp, "wb") as stream:
            np.savez_compressed(stream, meta=np.array(json.dumps(meta)), **arrays)
        tmp.replace(path)
        return path

    @classmethod
    def load(cls, path: str | Path) -> SimulationResult:
        """Read a result written by :meth:`save`.

        Parameters
        ----------
        path : str or pathlib.Path
            The ``.npz`` file.

        Raises
        ------
        ResultFileError
            If the file is missing, is not a flexobs result, or is corrupt.
        """
        path = Path(path)
        if not path.is_file():
            raise ResultFileError(f"result file {str(path)!r} does not exist")
        try:
            archive = np.load(path, allow_pickle=False)
            if not isinstance(archive, np.lib.npyio.NpzFile):
                raise ResultFileError(f"result file {str(path)!r} is not an .npz archive")
            with archive:
                meta = json.loads(str(archive["meta"]))
                arrays = {name: archive[name] for name in _ARRAYS}
        except (
            OSError,
            ValueError,
            KeyError,
            zipfile.BadZipFile,
            EOFError,
            zlib.error,
            NotImplementedError,
        ) as exc:
            if isinstance(exc, ResultFileError):
                raise
            raise ResultFileError(
                f"result file {str(path)!r} is not a readable flexobs result: {exc}"
            ) from exc
        required = ("format", "format_version", "robot_name", "robot_fingerprint",
                    "joint_names", "settings", "status", "message", "stats")  # fmt: skip
        if not isinstance(meta, dict):
            raise ResultFileError(f"result file {str(path)!r} is corrupt: metadata is not a table")
        if meta.get("format") != _FORMAT:
            raise ResultFileError(f"result file {str(path)!r} is not a flexobs simulation result")
        version = meta.get("format_version")
        if isinstance(version, bool) or version not in _READABLE_VERSIONS:
            raise ResultFileError(
                f"result file {str(path)!r} has format version {version!r}, this flexobs "
                f"reads versions {', '.join(map(str, _READABLE_VERSIONS))}"
            )
        if version >= 2:
            required += ("robot",)
        missing = [key for key in required if key not in meta]
        if missing:
            raise ResultFileError(f"result file {str(path)!r} is corrupt: metadata lacks {missing}")
        robot = meta.get("robot", {})
        if not isinstance(robot, dict):
            raise ResultFileError(
                f"result file {str(path)!r} is corrupt: the robot description is not a table"
            )
        n_samples = arrays["t"].shape[0]
        for name in _ARRAYS:
            if arrays[name].shape[:1] != (n_samples,):
                raise ResultFileError(
                    f"result file {str(path)!r} is corrupt: {name} has shape "
                    f"{arrays[name].shape}, expected {n_samples} samples"
                )
        try:
            return cls(
                **arrays,
                robot_name=meta["robot_name"],
                robot_fingerprint=meta["robot_fingerprint"],
                joint_names=tuple(meta["joint_names"]),
                settings=meta["settings"],
                status=meta["status"],
                message=meta["message"],
                stats=meta["stats"],
                robot=robot,
            )
        except ArgumentError as exc:
            raise ResultFileError(f"result file {str(path)!r} is corrupt: {exc}") from exc

    def to_csv(self, path: str | Path) -> Path:
        """Write a flat table: time, then every true, estimated and error component, and u.

        Column names are ``x1[joint]``, ``x1_hat[joint]``, ``x1_err[joint]``, ..., ``u[joint]``,
        ``qd[joint]``; the settings go in ``#`` comment lines at the top.

        Parameters
        ----------
        path : str or pathlib.Path
            Where to write the CSV file.
        """
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        columns = [self.t[:, None]]
        names = ["t"]
        error = self.error
        for i in range(4):
            for label, array in (("", self.x), ("_hat", self.x_hat), ("_err", error)):
                columns.append(array[:, i])
                names += [f"x{i + 1}{label}[{joint}]" for joint in self.joint_names]
        columns.append(self.u)
        names += [f"u[{joint}]" for joint in self.joint_names]
        columns.append(self.reference[:, 0])
        names += [f"qd[{joint}]" for joint in self.joint_names]
        header = "\n".join(
            [
                f"flexobs simulation result, robot {self.robot_name} "
                f"(fingerprint {self.robot_fingerprint}), status {self.status}",
                "units: t [s]; x1, x3 [rad]; x2, x4 [rad/s]; u [N·m]",
                "settings: " + json.dumps(self.settings),
                ",".join(names),
            ]
        )
        np.savetxt(path, np.hstack(columns), delimiter=",", header=header, comments="# ")
        return path


def load_result(path: str | Path) -> SimulationResult:
    """Read a saved :class:`SimulationResult`; see :meth:`SimulationResult.load`.

    Parameters
    ----------
    path : str or pathlib.Path
        The ``.npz`` file.
    """
    return SimulationResult.load(path)
