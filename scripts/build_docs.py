"""Build the API reference of flexobs from its docstrings with pdoc, failing on any warning.

    python scripts/build_docs.py [OUTPUT_FOLDER]      # default: docs/api
    python scripts/build_docs.py OUT --package NAME   # another package (the tests' bad one)

The docstrings are numpy style (pdoc's ``numpy`` docformat, which also turns Sphinx roles such
as ``:class:`Observer``` into links). The package docstring of ``flexobs`` is the landing page
(``flexobs.html``; ``index.html`` leads there).

Every warning raised while importing the package and rendering it (pdoc's, and any Python
warning) is printed and makes the build fail, and so does every cross-reference that pdoc
cannot turn into a link: a Sphinx role (``:func:`name```) that names nothing documented (or,
outside flexobs, nothing that imports), a Sphinx ``~`` shortening, which pdoc shows as it is, and
a backquoted dotted ``flexobs.`` name that names nothing at all; so does a paragraph ending in
reStructuredText's ``::`` (Markdown needs only the indentation of the block that follows).
The exit status is 0 for a clean build and 1 otherwise.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import re
import sys
import warnings
from pathlib import Path

PACKAGE = "flexobs"
DEFAULT_OUTPUT = Path("docs") / "api"

# Sphinx roles as pdoc reads them (pdoc.docstrings.rst), and backquoted dotted package names.
_ROLE = re.compile(r"(?::py)?:(?:mod|func|data|const|class|meth|attr|exc|obj):`([^`]+)`")
_DOTTED = r"(?<![`:\w])``?({}(?:\.\w+)+)(?:\(\))?``?(?!`)"  # .format(package name)


class ReferenceWarning(UserWarning):
    """A cross-reference in a docstring that the API reference cannot link."""


class MarkupWarning(UserWarning):
    """reStructuredText markup that pdoc shows as it is (a paragraph ending in ``::``)."""


def public_modules(package) -> list:
    """``package`` and every module below it with no part of its name starting with ``_``.

    pdoc itself follows a package's ``__all__`` to its submodules, which would leave out the
    modules that are not re-exported (``flexobs.estimators.gains``, ``flexobs.viewer``...).
    """
    modules = [package]
    for info in pkgutil.walk_packages(package.__path__, prefix=package.__name__ + "."):
        if not any(part.startswith("_") for part in info.name.split(".")):
            modules.append(importlib.import_module(info.name))
    return modules


def _resolve_lazy_exports(modules) -> None:
    """Bind the names of ``__all__`` that a module provides through ``__getattr__`` (PEP 562).

    pdoc looks exported names up in the module's ``__dict__`` only, so a name loaded on first
    use (``flexobs.write_bag``, which keeps the ROS 2 bag library unloaded until needed) would
    be reported as unresolvable. Binding it here changes nothing but this process's modules.
    """
    for module in modules:
        for name in getattr(module, "__all__", ()):
            if name in vars(module):
                continue
            try:
                importlib.import_module(f"{module.__name__}.{name}")
            except ImportError:
                vars(module)[name] = getattr(module, name)  # AttributeError: pdoc warns


def _list_every_submodule(all_modules) -> None:
    """Make each page's "Submodules" list every public submodule, not only those in __all__.

    pdoc lists a package's submodules from its ``__all__``, which names what the package
    re-exports; the reference should lead to every module it documents. Filled in on each
    module's documentation object (pdoc caches the list there), nothing else is touched.
    """
    for name, module in all_modules.items():
        vars(module)["submodules"] = [
            child
            for child_name, child in all_modules.items()
            if child_name.rpartition(".")[0] == name
        ]


def _is_rendered(doc) -> bool:
    return not doc.name.startswith("_") or (doc.name.startswith("__") and doc.name.endswith("__"))


def _documented(module) -> list:
    """The module and every member pdoc renders, classes' members included."""
    found = [module]
    stack = [m for m in module.members.values() if _is_rendered(m) and not m.is_inherited]
    while stack:
        doc = stack.pop()
        if doc.taken_from[0] != module.modulename:
            continue  # a re-export: checked where it is defined
        found.append(doc)
        if doc.kind == "class":
            stack.extend(m for m in doc.own_members if _is_rendered(m))
    return found


def _check_references(all_modules, package: str) -> None:
    """Warn (ReferenceWarning) about every cross-reference pdoc cannot link, and (MarkupWarning)
    about reStructuredText literal-block markers, which Markdown shows as they are."""
    from pdoc import render_helpers

    def is_public(doc) -> str:
        return "" if any(p.startswith("_") for p in doc.qualname.split(".")) else "yes"

    for module in all_modules.values():
        for doc in _documented(module):
            text = doc.docstring
            if not text:
                continue
            context = {"module": module, "all_modules": all_modules, "is_public": is_public}
            for line in text.splitlines():
                if line.rstrip().endswith("::"):
                    message = f"{doc.fullname}: {line.strip()!r} ends in '::', shown as it is"
                    warnings.warn(message, MarkupWarning, stacklevel=2)
            names = [(m, True) for m in _ROLE.findall(text)]
            names += [(m, False) for m in re.findall(_DOTTED.format(re.escape(package)), text)]
            for name, is_role in names:
                where = f"{doc.fullname}: {name!r}"
                if name.startswith("~"):
                    warnings.warn(
                        f"{where}: pdoc does not read Sphinx's '~'", ReferenceWarning, stacklevel=2
                    )
                    continue
                target = name.removesuffix("()")
                if not is_role and "." not in target:
                    continue
                namespace = doc.qualname if doc.kind == "class" else doc.qualname.rpartition(".")[0]
                if not is_role:
                    if not _exists(target):
                        message = f"{where} names nothing that exists"
                        warnings.warn(message, ReferenceWarning, stacklevel=2)
                    continue
                html = render_helpers.linkify(context, f"<code>{target}</code>", namespace)
                if "<a " not in html and not (target.split(".")[0] != package and _exists(target)):
                    message = f"{where} names nothing documented"
                    warnings.warn(message, ReferenceWarning, stacklevel=2)


def _exists(name: str) -> bool:
    """Whether the absolute dotted ``name`` (``numpy.linalg.solve``, ``flexobs.models``) exists."""
    if name.startswith(".") or "." not in name:
        return False
    parts = name.split(".")
    try:
        obj = importlib.import_module(parts[0])
    except ImportError:
        return False
    for i, part in enumerate(parts[1:], start=2):
        try:
            obj = getattr(obj, part)
        except AttributeError:
            try:
                obj = importlib.import_module(".".join(parts[:i]))
            except ImportError:
                return False
    return True


def build(output: Path, package: str = PACKAGE) -> list[warnings.WarningMessage]:
    """Render the reference into ``output`` and return every warning raised meanwhile.

    Parameters
    ----------
    output : pathlib.Path
        Folder for the HTML pages (created if missing).
    package : str
        The package to document.
    """
    import pdoc
    import pdoc.doc
    import pdoc.render

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        modules = public_modules(importlib.import_module(package))
        _resolve_lazy_exports(modules)
        pdoc.render.configure(docformat="numpy", footer_text=f"{package} API reference")
        all_modules = {m.__name__: pdoc.doc.Module.from_name(m.__name__) for m in modules}
        _list_every_submodule(all_modules)
        output.mkdir(parents=True, exist_ok=True)
        for module in all_modules.values():
            page = output / f"{module.fullname.replace('.', '/')}.html"
            page.parent.mkdir(parents=True, exist_ok=True)
            page.write_text(pdoc.render.html_module(module, all_modules), encoding="utf-8")
        if index := pdoc.render.html_index(all_modules):
            (output / "index.html").write_text(index, encoding="utf-8")
        if search := pdoc.render.search_index(all_modules):
            (output / "search.js").write_text(search, encoding="utf-8")
        _check_references(all_modules, package)
    return list(caught)


def main(argv: list[str] | None = None) -> int:
    """Build the reference; print the warnings; 0 when there were none, else 1.

    Parameters
    ----------
    argv : list of str, optional
        Command-line arguments (default: ``sys.argv[1:]``).
    """
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("output", nargs="?", type=Path, default=DEFAULT_OUTPUT)
    parser.add_argument("--package", default=PACKAGE, help=f"package to document ({PACKAGE})")
    args = parser.parse_args(argv)
    caught = build(args.output, args.package)
    for warning in caught:
        print(f"{warning.category.__name__}: {warning.message}", file=sys.stderr)
    if caught:
        print(f"{len(caught)} warning(s): the API reference is not clean", file=sys.stderr)
        return 1
    print(f"API reference written to {args.output / (args.package + '.html')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
