"""The examples in the public modules' docstrings run as written."""
import doctest
import importlib
import pkgutil

import pytest

import handopt


def _modules_with_examples():
    for info in pkgutil.walk_packages(handopt.__path__, "handopt."):
        if info.name.endswith("__main__") or ".kernels." in info.name:
            continue
        spec = importlib.util.find_spec(info.name)
        if spec and spec.origin and ">>> " in open(spec.origin, encoding="utf-8").read():
            yield info.name


MODULES = sorted(_modules_with_examples())


def test_some_modules_have_examples():
    assert {"handopt.families.base", "handopt.families.registry", "handopt.families.sampling"} <= set(MODULES)


@pytest.mark.parametrize("name", MODULES)
def test_examples(name):
    if name.startswith("handopt.plot"):
        pytest.importorskip("matplotlib")
    result = doctest.testmod(importlib.import_module(name), optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0 and result.failed == 0, result
