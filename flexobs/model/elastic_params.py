"""The elastic layer's parameters: joint stiffness K and rotor inertia B3, per joint.

Both can be given as a scalar (the same for every joint), a sequence in joint order, a mapping
from joint name to value, or read from an elastic-parameters TOML file kept beside the URDF:

    # puma560.elastic.toml
    [joints.joint1]
    stiffness = 2.0e4        # [N·m/rad] ([N/m] for a prismatic joint)
    rotor_inertia = 1.1413   # [kg·m²] ([kg] for a prismatic joint)

A full (n, n) stiffness matrix may be given as an array, for joints whose elasticity couples.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._validate import check_spd
from ..errors import ParameterError, ShapeError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib

__all__ = ["ElasticParameters", "read_elastic_parameters", "elastic_parameters_path"]

_QUANTITIES = ("stiffness", "rotor_inertia")


@dataclass(frozen=True)
class ElasticParameters:
    """Per-joint values read from an elastic-parameters file.

    Attributes
    ----------
    path : pathlib.Path
        The file.
    stiffness : dict of str to float
        Joint name -> stiffness [N·m/rad] or [N/m].
    rotor_inertia : dict of str to float
        Joint name -> rotor inertia reflected to the link side [kg·m²] or [kg].
    """

    path: Path
    stiffness: dict
    rotor_inertia: dict


def elastic_parameters_path(urdf_path: str | Path) -> Path:
    """The elastic-parameters file kept beside a URDF: ``<stem>.elastic.toml``.

    Parameters
    ----------
    urdf_path : str or pathlib.Path
        The URDF file.
    """
    urdf_path = Path(urdf_path)
    return urdf_path.with_name(urdf_path.stem + ".elastic.toml")


def read_elastic_parameters(path: str | Path) -> ElasticParameters:
    """Read an elastic-parameters TOML file.

    Parameters
    ----------
    path : str or pathlib.Path
        The TOML file.

    Raises
    ------
    ParameterError
        If the file is missing, is not valid TOML, or does not have the documented layout.
    """
    path = Path(path)
    if not path.is_file():
        raise ParameterError(f"elastic-parameters file {str(path)!r} does not exist")
    try:
        document = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise ParameterError(
            f"elastic-parameters file {str(path)!r} is not valid TOML: {exc}"
        ) from exc
    joints = document.get("joints")
    if not isinstance(joints, Mapping) or not joints:
        raise ParameterError(f"elastic-parameters file {str(path)!r} has no [joints.<name>] tables")
    values: dict[str, dict] = {quantity: {} for quantity in _QUANTITIES}
    for joint_name, table in joints.items():
        if not isinstance(table, Mapping):
            raise ParameterError(
                f"{str(path)!r}: joints.{joint_name} must be a table with keys "
                f"{', '.join(_QUANTITIES)}"
            )
        unknown = sorted(set(table) - set(_QUANTITIES))
        if unknown:
            raise ParameterError(
                f"{str(path)!r}: joints.{joint_name} has unknown keys {unknown}; "
                f"expected {', '.join(_QUANTITIES)}"
            )
        for quantity in _QUANTITIES:
            if quantity in table:
                value = table[quantity]
                if isinstance(value, bool) or not isinstance(value, (int, float)):
                    raise ParameterError(
                        f"{str(path)!r}: joints.{joint_name}.{quantity} = {value!r} is not a number"
                    )
                values[quantity][joint_name] = float(value)
    return ElasticParameters(path=path, **values)


def missing_quantities(stiffness, rotor_inertia) -> list[str]:
    """The names of the elastic quantities not given (None): "stiffness", "rotor_inertia"."""
    return [
        label
        for label, value in (("stiffness", stiffness), ("rotor_inertia", rotor_inertia))
        if value is None
    ]


def per_joint_vector(value, joint_names: Sequence[str], name: str, unit: str) -> np.ndarray:
    """Turn a scalar, sequence or mapping into a positive finite vector in joint order.

    Parameters
    ----------
    value : float, sequence of float or mapping of str to float
        The per-joint values.
    joint_names : sequence of str
        The joint names, in the order of the model's velocity vector.
    name : str
        The argument's name, for error messages.
    unit : str
        The unit, for error messages.

    Returns
    -------
    numpy.ndarray
        Shape (n,).
    """
    n = len(joint_names)
    if isinstance(value, Mapping):
        check_joint_coverage(value, joint_names, name, "is missing for joints")
        vector = np.array([_as_float(value[joint], f"{name}[{joint!r}]") for joint in joint_names])
    elif np.isscalar(value) or (isinstance(value, np.ndarray) and value.ndim == 0):
        vector = np.full(n, _as_float(value, name))
    else:
        try:
            vector = np.asarray(value, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ParameterError(
                f"{name} = {value!r} is not a number, sequence or mapping"
            ) from exc
        if vector.shape != (n,):
            raise ShapeError(
                f"{name} has shape {vector.shape}, expected ({n},): one value per joint "
                f"{list(joint_names)}"
            )
    bad = [
        f"{joint}={float(v)!r}"
        for joint, v in zip(joint_names, vector, strict=True)
        if not (math.isfinite(v) and v > 0)
    ]
    if bad:
        raise ParameterError(f"{name} must be positive and finite [{unit}], got {', '.join(bad)}")
    return vector


def check_joint_coverage(keys, joint_names: Sequence[str], source: str, missing_text: str):
    """ParameterError unless ``keys`` are exactly the joint names.

    The messages read ``{source} names unknown joints [...]; valid joint names are [...]`` and
    ``{source} {missing_text} [...]``.
    """
    unknown = [key for key in keys if key not in joint_names]
    if unknown:
        raise ParameterError(
            f"{source} names unknown joints {unknown}; valid joint names are {list(joint_names)}"
        )
    missing = [joint for joint in joint_names if joint not in keys]
    if missing:
        raise ParameterError(f"{source} {missing_text} {missing}")


def stiffness_matrix(value, joint_names: Sequence[str]) -> np.ndarray:
    """The stiffness matrix K, shape (n, n) [N·m/rad], from any accepted form.

    A 2-D array is taken as the full matrix and must be symmetric positive definite; anything
    else is read per joint and gives a diagonal matrix.
    """
    n = len(joint_names)
    if not isinstance(value, Mapping) and np.ndim(value) == 2:
        matrix = np.asarray(value, dtype=float)
        if matrix.shape != (n, n):
            raise ShapeError(f"stiffness matrix has shape {matrix.shape}, expected ({n}, {n})")
        if not np.all(np.isfinite(matrix)):
            raise ParameterError("stiffness matrix holds non-finite values")
        check_spd(matrix, "stiffness matrix K", ParameterError, symbol="K")
        return 0.5 * (matrix + matrix.T)
    return np.diag(per_joint_vector(value, joint_names, "stiffness", "N·m/rad or N/m"))


def _as_float(value, name: str) -> float:
    if isinstance(value, bool):
        raise ParameterError(f"{name} = {value!r} is not a number")
    try:
        return float(value)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"{name} = {value!r} is not a number") from exc
