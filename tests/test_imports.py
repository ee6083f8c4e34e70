"""Every module of the package imports (the quick suite, ``-m "not slow"``, still reaches each)."""

import importlib
import pkgutil

import pytest

import quadload_drake

MODULES = sorted(
    name for _, name, _ in pkgutil.walk_packages(quadload_drake.__path__, "quadload_drake.")
)


def test_the_package_has_its_modules():
    assert {
        "quadload_drake.cli",
        "quadload_drake.planning.collocation",
        "quadload_drake.systems.plant",
    } <= set(MODULES)


@pytest.mark.parametrize("name", MODULES)
def test_every_module_imports(name):
    assert importlib.import_module(name).__name__ == name
