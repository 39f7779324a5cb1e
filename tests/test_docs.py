"""The API reference and the docstrings it is made of.

The reference (pdoc, numpy docformat) builds without a single warning, and every public
function and class documents its parameters, with units for the numeric ones.

What is public, and what is checked:

- the functions and classes exported by ``flexobs`` at the top level and every name in the
  ``__all__`` of every public module or subpackage (a module is public when no part of its
  dotted name starts with ``_``), counted once each at the module that defines it; names
  defined outside flexobs (re-exported third-party objects) and values that are neither
  functions nor classes (constants, modules) are left out;
- the public methods of those classes, including classmethods and staticmethods and those
  inherited from flexobs base classes: every method whose name does not start with ``_``
  (so dunder methods are left out); properties have no parameters: each needs only a
  docstring or, when trivial, an entry in its class's ``Attributes`` section;
- each of these has a docstring; one with parameters has a numpy ``Parameters`` section that
  names every parameter of its signature and nothing else, except ``self``/``cls`` (never
  listed) and ``*args``/``**kwargs`` (described in prose: their names appear in the docstring).
  A class documents its constructor's parameters in its own docstring (or its ``__init__``'s);
  for a dataclass, whose constructor's parameters are its fields, an ``Attributes`` section
  does as well as ``Parameters`` (and may also list properties there). A class whose
  constructor is a builtin's (an exception taking a message) has no parameters to document;
- every numeric parameter states a unit in brackets, "[rad]", "[s]", "[N·m/rad]", "[-]" for a
  dimensionless number, "[count]" for a number of things. A parameter is numeric when its
  annotation or its documented type says float, int, complex, number, scalar, array_like or
  ndarray; one whose name or type says it is a seed or a random generator is exempt, and so
  are the non-numeric ones (str, bool, paths, callables even when their annotation mentions
  float, mappings to str, bool or dict such as "dict of int to str", arrays "of bool", robots,
  gains objects...).

Failures are reported all at once, one line per offending name.
"""

from __future__ import annotations

import importlib
import inspect
import os
import pkgutil
import re
import subprocess
import sys
from dataclasses import is_dataclass
from pathlib import Path

import flexobs

ROOT = Path(__file__).resolve().parent.parent

_SECTION_UNDERLINE = re.compile(r"^-{3,}\s*$")
_ENTRY = re.compile(r"^(?P<names>\*{0,2}\w+(?:\s*,\s*\*{0,2}\w+)*)\s*(?::\s*(?P<type>.*))?$")
_NUMERIC_WORDS = re.compile(
    r"\b(float|int|integer|complex|number|numbers|scalar|array_like|array-like|arraylike|"
    r"ndarray|Real|Integral|floating)\b"
)
_SEED_WORDS = re.compile(r"seed|Generator|rng", re.IGNORECASE)
_CALLABLE_WORDS = re.compile(r"callable", re.IGNORECASE)
# A mapping whose values are not numbers ("dict of int to str") is no number either.
_NON_NUMERIC_MAPPING = re.compile(r"^(dict|mapping)\b.*\bto\s+(str|bool|path|dict)", re.IGNORECASE)
# A unit: a bracketed group not written as an index (``x[0]``, ``a[i]``), nor inside a type's
# subscript (``Callable[[float], None]``), nor an interval starting at a number (``[0, t_final]``).
_UNIT = re.compile(r"(?<![\w\]\)\[])\[(?!\s*[-+]?\d[\d.eE+-]*\s*,)[^\[\]\n]+\]")
_SKIPPED_KINDS = (inspect.Parameter.VAR_POSITIONAL, inspect.Parameter.VAR_KEYWORD)


# --------------------------------------------------------------------------- what is public
def public_modules(package=flexobs) -> list:
    """Every public module of ``package``, the package itself first."""
    modules = [package]
    for info in pkgutil.walk_packages(package.__path__, prefix=package.__name__ + "."):
        if any(part.startswith("_") for part in info.name.split(".")):
            continue
        modules.append(importlib.import_module(info.name))
    return modules


def _defined_in_flexobs(obj) -> bool:
    return (getattr(obj, "__module__", None) or "").split(".")[0] == "flexobs"


def public_objects() -> dict[str, object]:
    """The public functions and classes by the dotted name of their definition."""
    found: dict[str, object] = {}
    for module in public_modules():
        for name in getattr(module, "__all__", ()):
            obj = getattr(module, name)
            if not (inspect.isclass(obj) or inspect.isfunction(obj)):
                continue
            if _defined_in_flexobs(obj):
                found[f"{obj.__module__}.{obj.__qualname__}"] = obj
    return found


def public_methods(cls) -> dict[str, object]:
    """The public methods of ``cls`` (not properties), by name, from flexobs classes only."""
    methods: dict[str, object] = {}
    for klass in reversed(cls.__mro__):
        if not _defined_in_flexobs(klass):
            continue
        for name, attr in vars(klass).items():
            if name.startswith("_") or isinstance(attr, property):
                continue
            if isinstance(attr, (staticmethod, classmethod)):
                attr = attr.__func__
            if inspect.isfunction(attr):
                methods[name] = attr
    return methods


def public_properties(cls) -> dict[str, tuple[type, property]]:
    """The public properties of ``cls`` from flexobs classes: name -> (defining class, property)."""
    found: dict[str, tuple[type, property]] = {}
    for klass in reversed(cls.__mro__):
        if _defined_in_flexobs(klass):
            for name, attr in vars(klass).items():
                if isinstance(attr, property) and not name.startswith("_"):
                    found[name] = (klass, attr)
    return found


# --------------------------------------------------------------------------- docstrings
def numpy_section(doc: str, title: str) -> dict[str, str] | None:
    """The entries of section ``title`` of a numpy docstring: name -> type line and text."""
    lines = doc.splitlines()
    start = None
    for i in range(len(lines) - 1):
        if lines[i].strip() == title and _SECTION_UNDERLINE.match(lines[i + 1].strip()):
            start = i + 2
            break
    if start is None:
        return None
    entries: dict[str, str] = {}
    current: list[str] = []
    for i in range(start, len(lines)):
        line = lines[i]
        if i + 1 < len(lines) and _SECTION_UNDERLINE.match(lines[i + 1].strip()) and line.strip():
            break  # the next section's title
        if line and not line[0].isspace():
            match = _ENTRY.match(line.strip())
            if match is None:
                current = []
                continue
            current = [match["type"] or ""]
            for name in match["names"].split(","):
                entries[name.strip().lstrip("*")] = current  # type: ignore[assignment]
        elif current:
            current.append(line.strip())
    return {name: "\n".join(text) for name, text in entries.items()}


def _signature(obj):
    try:
        return inspect.signature(obj)
    except (TypeError, ValueError):
        return None


def _constructor(cls):
    """The Python ``__init__`` (or ``__new__``) that constructs ``cls``, or None.

    None when the first one up the MRO is a builtin's (an exception taking a message, a class
    with no constructor of its own): there are then no parameters of flexobs's to document.
    """
    for klass in cls.__mro__:
        for name in ("__init__", "__new__"):
            attr = vars(klass).get(name)
            if attr is None:
                continue
            if isinstance(attr, staticmethod):
                attr = attr.__func__
            return attr if inspect.isfunction(attr) else None
    return None


def _is_numeric(parameter: inspect.Parameter, documented_type: str) -> bool:
    annotation = parameter.annotation
    if annotation is inspect.Parameter.empty:
        annotation = ""
    elif not isinstance(annotation, str):
        annotation = getattr(annotation, "__name__", repr(annotation))
    words = f"{annotation} {documented_type}"
    if _SEED_WORDS.search(parameter.name) or _SEED_WORDS.search(words):
        return False
    if _CALLABLE_WORDS.search(words):  # Callable[[float], ...] is a function, not a number
        return False
    if _NON_NUMERIC_MAPPING.search(documented_type.strip()):
        return False
    if re.search(r"\bof bool\b", documented_type):  # "numpy.ndarray of bool": flags, no number
        return False
    return bool(_NUMERIC_WORDS.search(words))


def docstring_problems(obj, *, is_class: bool | None = None) -> list[str]:
    """What is missing from the docstring of function or class ``obj`` (empty when none)."""
    is_class = inspect.isclass(obj) if is_class is None else is_class
    doc = inspect.getdoc(obj) if not is_class else (obj.__doc__ and inspect.cleandoc(obj.__doc__))
    if is_class:
        constructor = _constructor(obj)
        if constructor is None:
            return [] if doc else ["no docstring"]
        signature = _signature(constructor)
        if not doc and constructor.__doc__:
            doc = inspect.cleandoc(constructor.__doc__)
        elif doc and constructor.__doc__ and constructor.__name__ == "__init__":
            doc = doc + "\n\n" + inspect.cleandoc(constructor.__doc__)
        parameters = list(signature.parameters.values())[1:]  # self (cls for __new__)
    else:
        signature = _signature(obj)
        if signature is None:
            return [] if doc else ["no docstring"]
        parameters = list(signature.parameters.values())
        if parameters and _is_self(parameters[0], obj):
            parameters = parameters[1:]
    if not doc:
        return ["no docstring"]
    problems = []
    prose = [p for p in parameters if p.kind in _SKIPPED_KINDS]
    named = [p for p in parameters if p.kind not in _SKIPPED_KINDS]
    for p in prose:
        if not re.search(rf"\b{p.name}\b", doc):
            problems.append(f"*{p.name} not described")
    if not named:
        return problems
    section = numpy_section(doc, "Parameters")
    if section is None and is_class and is_dataclass(obj):
        section = numpy_section(doc, "Attributes")
    if section is None:
        problems.append(f"no Parameters section (parameters: {', '.join(p.name for p in named)})")
        return problems
    for p in named:
        if p.name not in section:
            problems.append(f"parameter {p.name} not documented")
        elif _is_numeric(p, section[p.name].split("\n", 1)[0]) and not _UNIT.search(
            section[p.name]
        ):
            problems.append(f"parameter {p.name} has no unit in brackets")
    known = {p.name for p in parameters}
    if not (is_class and is_dataclass(obj)):
        for name in section:
            if name not in known:
                problems.append(f"documents {name}, which is not a parameter")
    return problems


def _is_self(parameter: inspect.Parameter, obj) -> bool:
    """Whether ``parameter`` is the bound-by-convention first argument of a method."""
    return parameter.name in ("self", "cls") and "." in getattr(obj, "__qualname__", "")


def all_problems() -> list[str]:
    """One line per public function, class or method whose docstring falls short."""
    lines = []
    seen: set[int] = set()
    for name, obj in sorted(public_objects().items()):
        for problem in docstring_problems(obj):
            lines.append(f"{name}: {problem}")
        if not inspect.isclass(obj):
            continue
        for _, method in sorted(public_methods(obj).items()):
            if id(method) in seen:
                continue
            seen.add(id(method))
            for problem in docstring_problems(method, is_class=False):
                lines.append(f"{method.__module__}.{method.__qualname__}: {problem}")
        for prop_name, (klass, prop) in sorted(public_properties(obj).items()):
            if id(prop) in seen:
                continue
            seen.add(id(prop))
            if not property_documented(klass, prop_name, prop):
                lines.append(f"{klass.__module__}.{klass.__qualname__}.{prop_name}: no docstring")
    return lines


def property_documented(klass, name: str, prop: property) -> bool:
    """Whether property ``name`` has a docstring or an entry in its class's Attributes."""
    if (prop.__doc__ or "").strip():
        return True
    attributes = numpy_section(inspect.cleandoc(klass.__doc__ or ""), "Attributes") or {}
    return name in attributes


# --------------------------------------------------------------------------- the tests
def test_every_public_function_and_class_documents_its_parameters_with_units():
    problems = all_problems()
    assert not problems, f"{len(problems)} docstring problems:\n" + "\n".join(problems)


def test_the_checker_finds_a_badly_documented_function():
    def badly_documented(duration: float, gain, name: str, *args, flag: bool = False):
        """Run for a while.

        Parameters
        ----------
        duration : float
            How long.
        name : str
            What to call it.
        stiffness : float
            Not a parameter [N·m/rad].
        """

    problems = docstring_problems(badly_documented)
    assert sorted(problems) == sorted(
        [
            "*args not described",
            "parameter duration has no unit in brackets",
            "parameter gain not documented",
            "parameter flag not documented",
            "documents stiffness, which is not a parameter",
        ]
    )

    def undocumented(x):
        pass

    assert docstring_problems(undocumented) == ["no docstring"]

    def no_section(period: float):
        """The period [s], but in prose only."""

    assert docstring_problems(no_section) == ["no Parameters section (parameters: period)"]

    class Undocumented:
        """A class whose docstring forgets its constructor's parameter."""

        def __init__(self, samples: int):
            pass

        def method(self, x):
            pass

    assert docstring_problems(Undocumented) == ["no Parameters section (parameters: samples)"]
    assert docstring_problems(Undocumented.method) == ["no docstring"]

    class WithProperties:
        """Two properties, one listed here.

        Attributes
        ----------
        listed : float
            A trivial property, documented here [s].
        """

        @property
        def listed(self):
            return 1.0

        @property
        def unlisted(self):
            return 2.0

    props = vars(WithProperties)
    assert property_documented(WithProperties, "listed", props["listed"])
    assert not property_documented(WithProperties, "unlisted", props["unlisted"])

    def count_without_unit(samples: int, names: dict, fraction: float):
        """Count things.

        Parameters
        ----------
        samples : int
            How many.
        names : dict of int to float
            Joint index -> a number without a unit.
        fraction : float
            A number in [0, 1], an interval and no unit; not x[0] either.
        """

    assert docstring_problems(count_without_unit) == [
        "parameter samples has no unit in brackets",
        "parameter names has no unit in brackets",
        "parameter fraction has no unit in brackets",
    ]


def test_the_checker_accepts_a_well_documented_function_and_class():
    class Spring:
        """A linear spring.

        Parameters
        ----------
        stiffness : float
            Spring constant [N·m/rad].
        turns, preload : int
            Number of windings [count] and preload steps [count].
        seed : int
            Random seed; exempt from units.
        label : str
            Name shown in plots.
        names : dict of int to str
            Joint index -> name; a mapping to strings is no number.
        progress : Callable[[float], None]
            Called with the time; a function is no number.
        mask : numpy.ndarray of bool
            Flags, no numbers.
        """

        def __init__(self, stiffness, turns, preload, seed, label, names, progress, mask, **kwargs):
            """Extra keyword arguments (``kwargs``) are stored as they are."""

        def torque(self, angle):
            """Torque at deflection ``angle``.

            Parameters
            ----------
            angle : numpy.ndarray, shape (n,)
                Deflection q2 - q1 [rad].
            """

    assert docstring_problems(Spring) == []
    assert docstring_problems(Spring.torque) == []


def test_the_api_reference_builds_without_warnings(tmp_path):
    # In a subprocess: the build imports every module (the ROS 2 bag reader too) and turns
    # every warning into an error, neither of which should leak into the other tests.
    out = tmp_path / "api"
    completed = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "build_docs.py"), str(out)],
        capture_output=True,
        text=True,
        cwd=ROOT,
        check=False,
    )
    assert completed.returncode == 0, completed.stdout + completed.stderr
    assert (out / "flexobs.html").is_file()
    assert (out / "flexobs" / "estimators" / "observer.html").is_file()
    landing = (out / "flexobs.html").read_text(encoding="utf-8")
    assert "nonlinear velocity observers" in landing  # the package docstring is the landing page
    assert 'href="flexobs/viewer.html"' in landing  # every subpackage listed, not only __all__'s
    assert "flexobs.html" in (out / "index.html").read_text(encoding="utf-8")


def test_the_build_fails_on_warnings_and_broken_references(tmp_path):
    package = tmp_path / "badly_documented"
    package.mkdir()
    (package / "__init__.py").write_text(
        '''"""A package whose reference cannot build cleanly.

Its parts: :func:`nowhere`, :class:`~badly_documented.Thing`, ``badly_documented.missing``,
and :class:`Thing`, which is fine. An example::

    Thing()
"""

import warnings

warnings.warn("importing this package warns", DeprecationWarning, stacklevel=1)

__all__ = ["Thing", "use"]


class Thing:
    """A thing."""


def use():
    """Uses :meth:`Thing.nope`."""
''',
        encoding="utf-8",
    )
    completed = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "build_docs.py"), str(tmp_path / "api")]
        + ["--package", "badly_documented"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        env={**os.environ, "PYTHONPATH": str(tmp_path)},
        check=False,
    )
    assert completed.returncode == 1, completed.stdout + completed.stderr
    report = completed.stderr
    assert "importing this package warns" in report
    assert "'nowhere' names nothing documented" in report
    assert "'~badly_documented.Thing': pdoc does not read Sphinx's '~'" in report
    assert "'badly_documented.missing' names nothing that exists" in report
    assert "'Thing.nope' names nothing documented" in report
    assert "ends in '::', shown as it is" in report
    assert "6 warning(s)" in report  # and no more: :class:`Thing` itself links
