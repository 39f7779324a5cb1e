"""Build the API reference of flexobs from its docstrings with pdoc, failing on any warning.

    python scripts/build_docs.py [OUTPUT_FOLDER]      # default: docs/api

The docstrings are numpy style (pdoc's ``numpy`` docformat, which also turns Sphinx roles such
as ``:class:`Observer``` into links). The package docstring of ``flexobs`` is the landing page
(``flexobs.html``; ``index.html`` leads there).

Every warning raised while importing the package and rendering it (pdoc's, and any Python
warning) is printed and makes the build fail, and so does every cross-reference that pdoc
cannot turn into a link: a Sphinx role (``:func:`name```) or a backquoted dotted ``flexobs.``
name that names nothing documented, or a Sphinx ``~`` shortening, which pdoc shows as it is.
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
_DOTTED = re.compile(rf"(?<![`:\w])``?({PACKAGE}(?:\.\w+)+)(?:\(\))?``?(?!`)")


class ReferenceWarning(UserWarning):
    """A cross-reference in a docstring that the API reference cannot link."""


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


def _check_references(all_modules) -> None:
    """Warn (ReferenceWarning) about every cross-reference pdoc cannot link."""
    from pdoc import render_helpers

    def is_public(doc) -> str:
        return "" if any(p.startswith("_") for p in doc.qualname.split(".")) else "yes"

    for module in all_modules.values():
        for doc in _documented(module):
            text = doc.docstring
            if not text:
                continue
            names = [(m, True) for m in _ROLE.findall(text)]
            names += [(m, False) for m in _DOTTED.findall(text)]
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
                context = {"module": module, "all_modules": all_modules, "is_public": is_public}
                html = render_helpers.linkify(context, f"<code>{target}</code>", namespace)
                if "<a " not in html and not _is_external(target):
                    message = f"{where} names nothing documented"
                    warnings.warn(message, ReferenceWarning, stacklevel=2)


def _is_external(name: str) -> bool:
    """Whether ``name`` is a dotted name outside the package that imports (numpy, scipy...)."""
    root = name.split(".")[0]
    if root in ("", PACKAGE) or "." not in name:
        return False
    try:
        obj = importlib.import_module(root)
    except ImportError:
        return False
    for part in name.split(".")[1:]:
        try:
            obj = getattr(obj, part)
        except AttributeError:
            try:
                obj = importlib.import_module(f"{obj.__name__}.{part}")
            except (AttributeError, ImportError):
                return False
    return True


def build(output: Path) -> list[warnings.WarningMessage]:
    """Render the reference into ``output`` and return every warning raised meanwhile.

    Parameters
    ----------
    output : pathlib.Path
        Folder for the HTML pages (created if missing).
    """
    import pdoc
    import pdoc.doc
    import pdoc.render

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        package = importlib.import_module(PACKAGE)
        modules = public_modules(package)
        _resolve_lazy_exports(modules)
        pdoc.render.configure(docformat="numpy", footer_text=f"{PACKAGE} API reference")
        all_modules = {m.__name__: pdoc.doc.Module.from_name(m.__name__) for m in modules}
        output.mkdir(parents=True, exist_ok=True)
        for module in all_modules.values():
            page = output / f"{module.fullname.replace('.', '/')}.html"
            page.parent.mkdir(parents=True, exist_ok=True)
            page.write_text(pdoc.render.html_module(module, all_modules), encoding="utf-8")
        if index := pdoc.render.html_index(all_modules):
            (output / "index.html").write_text(index, encoding="utf-8")
        if search := pdoc.render.search_index(all_modules):
            (output / "search.js").write_text(search, encoding="utf-8")
        _check_references(all_modules)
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
    args = parser.parse_args(argv)
    caught = build(args.output)
    for warning in caught:
        print(f"{warning.category.__name__}: {warning.message}", file=sys.stderr)
    if caught:
        print(f"{len(caught)} warning(s): the API reference is not clean", file=sys.stderr)
        return 1
    print(f"API reference written to {args.output / (PACKAGE + '.html')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
