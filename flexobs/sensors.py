"""Sensor models: sampled, quantized, noisy and delayed encoder readings, and a noisy torque.

A :class:`Sensors` object describes what a real robot's controller reads at every sample
t_k = k / sample_rate: the link positions y1 (link encoders), the motor positions y2 reflected
to the link side (motor encoders, before the gearbox) and the motor torque u it logs. It is a
Python object and a TOML file:

    # robot.sensors.toml
    sample_rate = 1000.0     # [Hz]
    delay = 0                # whole samples by which positions reach the estimator late
    seed = 0                 # optional: the noise is then the same on every run
    [default]                # every joint, unless its own table overrides a key
    link_counts = 16384      # counts per revolution of the link encoder (absent: exact)
    motor_counts = 131072    # counts per revolution of the motor shaft (absent: exact)
    gear_ratio = 1.0         # motor-shaft revolutions per revolution of q2
    link_noise = 0.0         # [rad] ([m] for a prismatic joint), standard deviation
    motor_noise = 0.0        # [rad] ([m]), on q2, standard deviation
    torque_noise = 0.0       # [N·m] ([N]), standard deviation on the logged torque
    [joints.joint1]          # a joint of the robot, by its URDF name
    gear_ratio = 62.61

How a reading is made, per joint (:meth:`Sensors.measure`):

1. Quantization. A link encoder of ``link_counts`` counts per revolution reads q1 in steps of
   2π / link_counts [rad]; a motor encoder of ``motor_counts`` counts per revolution of the motor
   shaft, which turns ``gear_ratio`` times per revolution of q2, reads q2 in steps of
   2π / (motor_counts · gear_ratio) [rad]. The reading is the nearest count (``numpy.rint``:
   ties to even), so the error lies within ± step / 2, zero at a count. For a prismatic joint the
   counts are read per metre of travel instead of per revolution: steps 1 / link_counts and
   1 / (motor_counts · gear_ratio) [m] (``gear_ratio`` is then motor-shaft revolutions per metre).
   An absent count means an exact reading.
2. Noise. Gaussian noise of standard deviation ``link_noise``, ``motor_noise`` and
   ``torque_noise`` is added to the quantized positions and to the applied torque. The three
   noise sequences are drawn from one seeded generator in a fixed order, whatever their sizes, so
   changing one standard deviation never changes the others' draws.
3. Delay. Positions reach the estimator ``delay`` samples late: row k of y1 and y2 holds the
   reading of row k - delay, and the first ``delay`` rows repeat the reading of row 0. The torque
   is not delayed (the controller knows what it applied).

The gear ratio's sign (a motor turning the other way) plays no part in quantization, so
``gear_ratio`` must be positive. :meth:`Sensors.equivalent_noise` gives the standard deviation of
the reading error of each encoder, sqrt(step² / 12 + noise²).
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field, fields
from numbers import Integral, Real
from pathlib import Path

import numpy as np

from .errors import ArgumentTypeError, SensorError, ShapeError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib

__all__ = ["JointSensors", "Sensors", "SensorArrays"]

#: The keys of a sensor file's top level.
TOP_KEYS = ("sample_rate", "delay", "seed", "default", "joints")
#: The keys of its [default] and [joints.<name>] tables.
JOINT_KEYS = ("link_counts", "motor_counts", "gear_ratio", "link_noise", "motor_noise",
              "torque_noise")  # fmt: skip


def _positive(value, name: str, unit: str = "", *, allow_none: bool = False):
    """A positive finite number, or None when ``allow_none``; SensorError otherwise."""
    if value is None and allow_none:
        return None
    if isinstance(value, bool) or not isinstance(value, Real) or not math.isfinite(value):
        raise SensorError(f"{name} must be a positive finite number{unit}, got {value!r}")
    if not value > 0:
        raise SensorError(f"{name} must be positive{unit}, got {value!r}")
    return int(value) if isinstance(value, Integral) else float(value)


def _non_negative(value, name: str, unit: str) -> float:
    if isinstance(value, bool) or not isinstance(value, Real) or not math.isfinite(value):
        raise SensorError(f"{name} must be a finite number{unit}, got {value!r}")
    if value < 0:
        raise SensorError(f"{name} must be zero or positive{unit} (a standard deviation), got "
                          f"{value!r}")  # fmt: skip
    return float(value)


def _whole(value, name: str, what: str) -> int:
    if isinstance(value, bool) or not isinstance(value, Integral):
        raise SensorError(f"{name} must be a whole number ({what}), got {value!r}")
    if value < 0:
        raise SensorError(f"{name} must be zero or positive ({what}), got {value!r}")
    return int(value)


def _check_keys(table, valid: tuple[str, ...], where: str) -> dict:
    if not isinstance(table, dict):
        raise SensorError(f"{where} must be a table of keys, got {table!r}")
    unknown = sorted(set(table) - set(valid))
    if unknown:
        raise SensorError(
            f"{where} has unknown key(s) {', '.join(map(repr, unknown))}; valid keys are "
            f"{', '.join(valid)}"
        )
    return dict(table)


@dataclass(frozen=True)
class JointSensors:
    """The encoders and torque signal of one joint.

    Parameters
    ----------
    link_counts : int or float or None
        Counts per revolution of the link encoder [count/rev] (per metre for a prismatic
        joint, [count/m]); None: exact.
    motor_counts : int or float or None
        Counts per revolution of the motor shaft (the encoder sits before the gearbox)
        [count/rev]; None: exact.
    gear_ratio : float
        Motor-shaft revolutions per revolution of q2 [-] (per metre for a prismatic joint,
        [rev/m]), > 0.
    link_noise : float
        Standard deviation of the noise on y1 [rad] ([m] for a prismatic joint).
    motor_noise : float
        Standard deviation of the noise on y2 (link side) [rad] ([m]).
    torque_noise : float
        Standard deviation of the noise on the logged torque [N·m] ([N]).
    """

    link_counts: int | float | None = None
    motor_counts: int | float | None = None
    gear_ratio: float = 1.0
    link_noise: float = 0.0
    motor_noise: float = 0.0
    torque_noise: float = 0.0

    def __post_init__(self) -> None:
        self._set(*self._checked(self.__dict__, "JointSensors"))

    @staticmethod
    def _checked(values: dict, where: str) -> tuple:
        """The six checked values of ``values`` (all keys present), naming ``where``."""
        return (
            _positive(values["link_counts"], f"{where}: link_counts", " (counts per revolution)",
                      allow_none=True),
            _positive(values["motor_counts"], f"{where}: motor_counts",
                      " (counts per revolution)", allow_none=True),
            _positive(values["gear_ratio"], f"{where}: gear_ratio",
                      " (motor-shaft revolutions per revolution of q2)"),
            _non_negative(values["link_noise"], f"{where}: link_noise", " [rad or m]"),
            _non_negative(values["motor_noise"], f"{where}: motor_noise", " [rad or m]"),
            _non_negative(values["torque_noise"], f"{where}: torque_noise", " [N·m or N]"),
        )  # fmt: skip

    def _set(self, *values) -> None:
        for item, value in zip(fields(self), values, strict=True):
            object.__setattr__(self, item.name, value)

    def replace(self, overrides: dict, where: str = "joint") -> JointSensors:
        """A copy with the keys of ``overrides`` replaced (a ``[joints.<name>]`` table).

        Parameters
        ----------
        overrides : dict
            Field name -> new value, in the units of the fields above.
        where : str
            What the overrides come from, for error messages.
        """
        overrides = _check_keys(overrides, JOINT_KEYS, where)
        values = {**self.as_dict(), **overrides}
        checked = self._checked(values, where)
        return JointSensors(*checked)

    def as_dict(self) -> dict:
        """The six settings by key (counts None when exact)."""
        return {item.name: getattr(self, item.name) for item in fields(self)}


@dataclass(frozen=True)
class SensorArrays:
    """A sensor description resolved for the joints of one robot, one entry per joint.

    Attributes
    ----------
    joint_names : tuple of str
    link_step, motor_step : numpy.ndarray, shape (n,)
        Quantization steps of y1 and y2 (link side) [rad or m]; 0 where the reading is exact.
    link_noise, motor_noise, torque_noise : numpy.ndarray, shape (n,)
        Noise standard deviations [rad or m], [rad or m], [N·m or N].
    """

    joint_names: tuple
    link_step: np.ndarray
    motor_step: np.ndarray
    link_noise: np.ndarray
    motor_noise: np.ndarray
    torque_noise: np.ndarray


@dataclass(frozen=True)
class Sensors:
    """A sensor description: sample rate, delay, seed and per-joint encoders (module docstring).

    Parameters
    ----------
    sample_rate : float
        Samples per second [Hz], > 0.
    default : JointSensors or dict
        The sensors of every joint that its own table does not override.
    joints : dict of str to dict
        Per-joint overrides, joint name -> {key: value} with keys of :class:`JointSensors`.
        Names are checked against a robot's when the description is resolved
        (:meth:`for_joints`).
    delay : int
        Whole samples by which the positions y1, y2 arrive late, >= 0 [samples].
    seed : int or None
        Seed of the noise when none is given to :meth:`measure`.

    Raises
    ------
    SensorError
        For an unknown key, a rate, count or gear ratio that is not positive, a negative noise,
        a delay or seed that is not a whole number >= 0.
    """

    sample_rate: float
    default: JointSensors = field(default_factory=JointSensors)
    joints: dict = field(default_factory=dict)
    delay: int = 0
    seed: int | None = None

    def __post_init__(self) -> None:
        rate = _positive(self.sample_rate, "sample_rate", " [Hz]")
        default = self.default
        if isinstance(default, dict):
            default = JointSensors().replace(default, "[default]")
        elif not isinstance(default, JointSensors):
            raise ArgumentTypeError(
                f"default must be a JointSensors or a dict, got {type(default).__name__}"
            )
        if not isinstance(self.joints, dict):
            raise SensorError(f"joints must be a table of joint tables, got {self.joints!r}")
        joints = {}
        for name, table in self.joints.items():
            where = f"[joints.{name}]"
            default.replace(table, where)  # checks keys and values
            joints[str(name)] = dict(table)
        delay = _whole(self.delay, "delay", "samples by which positions arrive late")
        seed = None if self.seed is None else _whole(self.seed, "seed", "a noise seed")
        object.__setattr__(self, "sample_rate", float(rate))
        object.__setattr__(self, "default", default)
        object.__setattr__(self, "joints", joints)
        object.__setattr__(self, "delay", delay)
        object.__setattr__(self, "seed", seed)

    # ------------------------------------------------------------------ constructors
    @classmethod
    def ideal(cls, sample_rate: float) -> Sensors:
        """Exact, noise-free readings at ``sample_rate`` [Hz].

        Parameters
        ----------
        sample_rate : float
            Samples per second [Hz].
        """
        return cls(sample_rate)

    @classmethod
    def quantized(
        cls, sample_rate: float, link_bits: int = 14, motor_bits: int = 17, gear_ratios=None
    ) -> Sensors:
        """Encoders of 2^link_bits counts per link revolution and 2^motor_bits per motor turn.

        Parameters
        ----------
        sample_rate : float
            Samples per second [Hz].
        link_bits, motor_bits : int
            Encoder resolutions [bit].
        gear_ratios : float or dict of str to float, optional
            One gear ratio for every joint, or joint name -> gear ratio (other joints 1) [-].
        """
        bits = {}
        for name, value in (("link_bits", link_bits), ("motor_bits", motor_bits)):
            if isinstance(value, bool) or not isinstance(value, Integral) or not 1 <= value <= 62:
                raise SensorError(f"{name} must be a whole number from 1 to 62, got {value!r}")
            bits[name] = int(value)
        default = {"link_counts": 2 ** bits["link_bits"], "motor_counts": 2 ** bits["motor_bits"]}
        joints = {}
        if isinstance(gear_ratios, dict):
            joints = {name: {"gear_ratio": ratio} for name, ratio in gear_ratios.items()}
        elif gear_ratios is not None:
            default["gear_ratio"] = gear_ratios
        return cls(sample_rate, default, joints)

    @classmethod
    def from_dict(cls, document: dict, *, source: str = "the sensor description") -> Sensors:
        """A description from a dict of the TOML file's layout (module docstring).

        Parameters
        ----------
        document : dict
            The parsed TOML document.
        source : str
            What the document comes from, for error messages.
        """
        document = _check_keys(document, TOP_KEYS, source)
        if "sample_rate" not in document:
            raise SensorError(f"{source} has no sample_rate [Hz]")
        joints = document.get("joints", {})
        if not isinstance(joints, dict) or not all(isinstance(t, dict) for t in joints.values()):
            raise SensorError(
                f"{source}: joints must hold one table per joint, [joints.<joint name>], got "
                f"{joints!r}"
            )
        return cls(
            document["sample_rate"],
            JointSensors().replace(document.get("default", {}), "[default]"),
            joints,
            document.get("delay", 0),
            document.get("seed"),
        )

    @classmethod
    def from_toml(cls, path: str | Path) -> Sensors:
        """Read a sensor file (module docstring).

        Parameters
        ----------
        path : str or pathlib.Path
            The TOML file.

        Raises
        ------
        SensorError
            If the file is missing, not TOML, or describes invalid sensors (naming the file).
        """
        path = Path(path)
        try:
            document = tomllib.loads(path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise SensorError(f"sensor file {str(path)!r} does not exist") from None
        except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
            raise SensorError(
                f"sensor file {str(path)!r} is not a readable TOML file: {exc}"
            ) from exc
        try:
            return cls.from_dict(document, source=f"sensor file {str(path)!r}")
        except SensorError as exc:
            message = str(exc)
            if not message.startswith("sensor file"):
                message = f"sensor file {str(path)!r}: {message}"
            raise SensorError(message) from None

    def to_toml(self, path: str | Path) -> Path:
        """Write the description as a sensor file that :meth:`from_toml` reads back equal.

        Parameters
        ----------
        path : str or pathlib.Path
            The TOML file to write.
        """
        path = Path(path)
        lines = ["# flexobs sensor description", f"sample_rate = {self.sample_rate!r}  # [Hz]",
                 f"delay = {self.delay}  # samples"]  # fmt: skip
        if self.seed is not None:
            lines.append(f"seed = {self.seed}")
        lines += ["", "[default]"] + _toml_table(self.default.as_dict())
        for name, table in self.joints.items():
            lines += ["", f"[joints.{_toml_key(name)}]"] + _toml_table(table)
        path.write_text("\n".join(lines) + "\n", encoding="utf-8")
        return path

    def describe(self) -> dict:
        """A JSON-serialisable dict that :meth:`from_dict` turns back into an equal description."""
        description = {
            "sample_rate": self.sample_rate,
            "delay": self.delay,
            "default": {k: v for k, v in self.default.as_dict().items() if v is not None},
            "joints": {name: dict(table) for name, table in self.joints.items()},
        }
        if self.seed is not None:
            description["seed"] = self.seed
        return description

    # ------------------------------------------------------------------ use
    @property
    def sample_period(self) -> float:
        """1 / sample_rate [s]."""
        return 1.0 / self.sample_rate

    def joint(self, name: str) -> JointSensors:
        """The sensors of joint ``name``: the default with its own table's overrides.

        Parameters
        ----------
        name : str
            A joint name.
        """
        table = self.joints.get(name)
        return self.default if table is None else self.default.replace(table, f"[joints.{name}]")

    def for_joints(self, joint_names, joint_types=None) -> SensorArrays:
        """Resolve the description for a robot's joints.

        Parameters
        ----------
        joint_names : sequence of str
            The robot's joint names, in joint order.
        joint_types : sequence of {"revolute", "prismatic"}, optional
            Per joint; all revolute by default. Prismatic joints count per metre.

        Raises
        ------
        SensorError
            If a [joints.<name>] table names a joint the robot does not have.
        """
        names = tuple(str(name) for name in joint_names)
        n = len(names)
        types = ("revolute",) * n if joint_types is None else tuple(joint_types)
        if len(types) != n or not set(types) <= {"revolute", "prismatic"}:
            raise SensorError(
                f"joint_types must be {n} of 'revolute' or 'prismatic', got {joint_types!r}"
            )
        unknown = [name for name in self.joints if name not in names]
        if unknown:
            raise SensorError(
                f"the sensors' [joints.<name>] tables name joint(s) "
                f"{', '.join(map(repr, unknown))} that the robot does not have; its joints are "
                f"{', '.join(names)}"
            )
        arrays = np.zeros((5, n))
        for i, (name, kind) in enumerate(zip(names, types, strict=True)):
            joint = self.joint(name)
            turn = 2.0 * math.pi if kind == "revolute" else 1.0  # a revolution, or a metre
            if joint.link_counts is not None:
                arrays[0, i] = turn / joint.link_counts
            if joint.motor_counts is not None:
                arrays[1, i] = turn / (joint.motor_counts * joint.gear_ratio)
            arrays[2:, i] = joint.link_noise, joint.motor_noise, joint.torque_noise
        return SensorArrays(names, *arrays)

    def equivalent_noise(self, joint_names, joint_types=None) -> tuple[np.ndarray, np.ndarray]:
        """Standard deviation of each encoder's reading error, quantization and noise together.

        A reading error uniform in ± step / 2 has standard deviation step / sqrt(12); the
        noise is independent of it, so the two add in squares.

        Parameters
        ----------
        joint_names : sequence of str, length n
            The robot's joints, in its order.
        joint_types : sequence of {"revolute", "prismatic"}, length n, optional
            Default: all revolute.

        Returns
        -------
        (numpy.ndarray, numpy.ndarray), each shape (n,)
            For y1 and y2 [rad or m].
        """
        arrays = self.for_joints(joint_names, joint_types)
        link = np.hypot(arrays.link_step / math.sqrt(12.0), arrays.link_noise)
        motor = np.hypot(arrays.motor_step / math.sqrt(12.0), arrays.motor_noise)
        return link, motor

    def measure(self, q1, q2, u, *, joint_names=None, joint_types=None, rng=None, seed=None):
        """The readings of true positions and torques through these sensors (module docstring).

        Parameters
        ----------
        q1, q2 : array_like, shape (N, n)
            True link and motor positions (link side) at the samples [rad or m].
        u : array_like, shape (N, n)
            Applied torques [N·m or N].
        joint_names : sequence of str, optional
            Joint names (default joint1 ... jointn), to resolve [joints.*] tables.
        joint_types : sequence of str, optional
            "revolute" or "prismatic" per joint (default all revolute).
        rng : numpy.random.Generator, optional
            Source of the noise; otherwise one seeded with ``seed``, else with :attr:`seed`.
        seed : int, optional

        Returns
        -------
        (y1, y2, u_measured) : numpy.ndarray, each shape (N, n)
        """
        arrays = []
        for name, value in (("q1", q1), ("q2", q2), ("u", u)):
            try:
                array = np.array(value, dtype=float)
            except (TypeError, ValueError) as exc:
                raise ArgumentTypeError(
                    f"{name} must be an array of numbers, got {value!r}"
                ) from exc
            if array.ndim != 2 or (arrays and array.shape != arrays[0].shape):
                expected = "(N, n)" if not arrays else str(arrays[0].shape)
                raise ShapeError(f"{name} has shape {array.shape}, expected {expected}")
            if not np.all(np.isfinite(array)):
                raise SensorError(f"{name} holds non-finite values")
            arrays.append(array)
        y1, y2, u_measured = arrays
        count, n = y1.shape
        if joint_names is None:
            joint_names = [f"joint{i + 1}" for i in range(n)]
        if len(joint_names) != n:
            raise ShapeError(f"joint_names has {len(joint_names)} names, expected {n}")
        resolved = self.for_joints(joint_names, joint_types)
        if rng is None:
            rng = np.random.default_rng(self.seed if seed is None else seed)
        elif not isinstance(rng, np.random.Generator):
            raise ArgumentTypeError(f"rng must be a numpy.random.Generator, got {rng!r}")
        for reading, step in ((y1, resolved.link_step), (y2, resolved.motor_step)):
            counted = step > 0
            reading[:, counted] = np.rint(reading[:, counted] / step[counted]) * step[counted]
        # Always three draws of the same size, so that each noise depends on the seed alone.
        noise = rng.standard_normal((3, count, n))
        y1 += noise[0] * resolved.link_noise
        y2 += noise[1] * resolved.motor_noise
        u_measured += noise[2] * resolved.torque_noise
        if self.delay:
            for reading in (y1, y2):
                late = min(self.delay, count)
                reading[late:] = reading[: count - late].copy()
                reading[1:late] = reading[0]
        return y1, y2, u_measured


def _toml_key(name: str) -> str:
    bare = name.replace("_", "").replace("-", "").isalnum() and name.isascii()
    return name if bare else '"' + name.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _toml_table(values: dict) -> list[str]:
    return [f"{key} = {value!r}" for key, value in values.items() if value is not None]
