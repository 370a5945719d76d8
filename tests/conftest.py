"""Fixtures shared by the test modules."""

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"
TESTS = Path(__file__).resolve().parent


@pytest.fixture(scope="session")
def load_benchmark():
    """``load_benchmark(name)``: the module ``benchmarks/<name>.py`` (the scripts are not a package)."""

    def load(name: str):
        spec = importlib.util.spec_from_file_location(name, BENCHMARKS / f"{name}.py")
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
        return module

    return load


_CALL = ("import importlib, json, sys; sys.path.insert(0, sys.argv[1]); "
         "result = getattr(importlib.import_module(sys.argv[2]), sys.argv[3])(*json.loads(sys.argv[4])); "
         "print(); print(json.dumps(result))")


@pytest.fixture(scope="session")
def portable_call():
    """``portable_call(module, function, *args)``: ``function(*args)`` of ``tests/<module>.py``, run in a fresh
    Python process in the portable determinism mode (``WAREHOUSE_RL_DETERMINISM=portable``), its JSON result.

    A fixture that claims the same bits on any x86-64 CPU is recorded and
    checked this way; the process inherits the rest of the environment, so
    ``make test-lowered-cpu`` checks it again with the CPU's features turned down.
    """

    def call(module: str, function: str, *args):
        done = subprocess.run([sys.executable, "-c", _CALL, str(TESTS), module, function, json.dumps(args)],
                              env={**os.environ, "WAREHOUSE_RL_DETERMINISM": "portable"}, capture_output=True,
                              text=True, check=False)
        assert done.returncode == 0, f"{module}.{function}{args} failed:\n{done.stderr[-3000:]}"
        return json.loads(done.stdout.rstrip().splitlines()[-1])

    return call
