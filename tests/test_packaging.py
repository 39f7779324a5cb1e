"""The installed package is complete: every subpackage is listed in pyproject.toml."""

from __future__ import annotations

from pathlib import Path

from flexobs.model.elastic_params import tomllib

ROOT = Path(__file__).resolve().parent.parent


def test_every_subpackage_is_installed():
    config = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    listed = set(config["tool"]["setuptools"]["packages"])
    found = {
        ".".join(init.parent.relative_to(ROOT).parts)
        for init in (ROOT / "flexobs").rglob("__init__.py")
    }
    assert found <= listed, f"missing from pyproject.toml: {sorted(found - listed)}"
    assert "flexobs.urdf" in listed  # the bundled models, mapped from urdf/
