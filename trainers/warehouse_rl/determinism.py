"""How exactly a seeded run repeats, and the settings under which it repeats on any x86-64 CPU.

A seed fixes every random draw (the env's maps and starts, exploration,
network initialisation, minibatches), so what is left to vary is arithmetic:
torch's float32 kernels pick vector instructions by CPU (AVX2, AVX-512, ...)
and MKL's matrix products pick their kernels by CPU too. Two CPUs can then
round a sum differently in its last bit, and a training run amplifies one bit
into another trajectory. Two modes, chosen by :func:`use`, the
``WAREHOUSE_RL_DETERMINISM`` variable or ``warehouse-rl --determinism``:

- ``"fast"`` (the default): the fastest kernels for this CPU. A seeded run
  repeats bit for bit on the same machine: the same CPU model, the same
  versions of torch, numpy and this package. Across CPUs, DQN and the shared
  policy agree only as statistics (``docs/determinism.md`` gives the spread).
  Tabular Q-learning and the env use numpy's exact arithmetic only, and
  repeat bit for bit on any x86-64 CPU in either mode.
- ``"portable"``: :data:`PORTABLE_SETTINGS`: MKL's conditional numerical
  reproducibility (``MKL_CBWR=COMPATIBLE``: the same matrix-product kernels
  on every x86-64 CPU) and torch's CPU kernels without vector extensions
  (``ATEN_CPU_CAPABILITY=default``). A seeded run then repeats bit for bit on
  any x86-64 CPU, with the same package versions and the learners' own thread
  setting (one torch thread). It costs speed: ``benchmarks/determinism.py``.

torch reads both settings once, at its first computation (MKL at its first
matrix product), so they must be in place before that: :func:`use` sets them
and then checks that they took effect, and raises if torch had already
computed with others.
"""

from __future__ import annotations

import ctypes
import os
import platform
from pathlib import Path

MODES = ("fast", "portable")
"""The determinism modes; the first is the default."""

VARIABLE = "WAREHOUSE_RL_DETERMINISM"
"""The environment variable that chooses the mode (``fast`` or ``portable``); unset means ``fast``."""

PORTABLE_SETTINGS = {"MKL_CBWR": "COMPATIBLE", "ATEN_CPU_CAPABILITY": "default"}
"""The environment of the ``portable`` mode: read by MKL and torch at their first computation."""

_MKL_BRANCHES = {1: "off", 2: "AUTO", 3: "COMPATIBLE"}
"""MKL's code-path branch numbers (``mkl_cbwr_get(MKL_CBWR_BRANCH)``) that this module names."""


class DeterminismError(RuntimeError):
    """The mode asked for is not the one torch computes in (it had computed before the settings were made)."""


def requested() -> str:
    """The mode that ``WAREHOUSE_RL_DETERMINISM`` asks for (``fast`` when unset); a bad value is a ValueError."""
    mode = os.environ.get(VARIABLE, "").strip() or MODES[0]
    if mode not in MODES:
        raise ValueError(f"{VARIABLE}={mode!r} is not a determinism mode: set it to one of {', '.join(MODES)}")
    return mode


def use(mode: str) -> None:
    """Run this process (and the processes it starts) in ``mode``; raise if torch has already computed otherwise.

    ``portable`` sets :data:`PORTABLE_SETTINGS` and ``WAREHOUSE_RL_DETERMINISM``
    in ``os.environ`` (worker processes inherit them), then checks with torch
    that they are in effect; ``fast`` changes nothing. Call it before anything
    computes with torch, for example first thing in a script.
    """
    if mode not in MODES:
        raise ValueError(f"unknown determinism mode {mode!r}: choose one of {', '.join(MODES)}")
    if mode == "portable":
        clashes = [f"{name}={os.environ[name]}" for name in _settings_to_make()
                   if os.environ.get(name) is not None]
        if clashes:
            raise ValueError(f"portable determinism needs {', '.join(f'{k}={v}' for k, v in PORTABLE_SETTINGS.items())}"
                             f", but the environment sets {', '.join(clashes)}: unset it or choose the fast mode")
        export_portable_settings()
    os.environ[VARIABLE] = mode
    require()


def _settings_to_make() -> list[str]:
    """The portable settings that the environment does not already hold (as given or with MKL's ``,STRICT``)."""
    return [name for name, value in PORTABLE_SETTINGS.items()
            if os.environ.get(name, "").split(",")[0].strip().lower() != value.lower()]


def export_portable_settings() -> None:
    """Put :data:`PORTABLE_SETTINGS` into ``os.environ`` where absent (``import warehouse_rl`` does so when
    ``WAREHOUSE_RL_DETERMINISM=portable``); a setting the environment gives otherwise is kept, and
    :func:`require` then reports it."""
    for name in _settings_to_make():
        os.environ.setdefault(name, PORTABLE_SETTINGS[name])


def require() -> None:
    """Raise if ``WAREHOUSE_RL_DETERMINISM`` asks for ``portable`` but torch computes with this CPU's own kernels.

    The learners call it before they build a network, so that a run asked to
    be portable never trains otherwise. Without torch installed there is
    nothing to check (numpy's arithmetic is exact).
    """
    if requested() == "portable" and current() != "portable":
        state = torch_settings()
        raise DeterminismError(
            f"determinism mode 'portable' was asked for, but torch computes with CPU capability "
            f"{state['capability']} and MKL branch {state['mkl_cbwr']}: torch reads its settings at its first "
            f"computation, so set {VARIABLE}=portable before starting Python (or call "
            f"warehouse_rl.determinism.use('portable') before anything computes with torch)")


def current() -> str:
    """The mode torch computes in now: ``portable`` when its settings are in effect, else ``fast``."""
    state = torch_settings()
    if state is None:
        return requested()
    return "portable" if state["capability"] == "DEFAULT" and state["mkl_cbwr"] in ("COMPATIBLE", None) else "fast"


def torch_settings() -> dict | None:
    """torch's CPU capability and MKL's branch as torch uses them (``None`` without torch).

    Reading them fixes them: torch keeps the capability it reads first.
    """
    try:
        import torch
    except ImportError:
        return None
    return {"capability": torch.backends.cpu.get_cpu_capability(), "mkl_cbwr": _mkl_branch(torch)}


def _mkl_branch(torch) -> str | None:
    """MKL's code-path branch in torch's own MKL (``None`` where torch has no MKL or does not export it)."""
    if not torch.backends.mkl.is_available():
        return None
    try:
        library = ctypes.CDLL(str(Path(torch.__file__).parent / "lib" / "libtorch_cpu.so"))
        get = library.mkl_serv_cbwr_get
    except (OSError, AttributeError):
        return None
    get.restype, get.argtypes = ctypes.c_int, [ctypes.c_int]
    branch = get(1)  # MKL_CBWR_BRANCH
    return _MKL_BRANCHES.get(branch, str(branch))


def cpu_model() -> str:
    """The CPU's model name (from Linux's /proc/cpuinfo, else what the platform module says)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown CPU"


def machine() -> dict:
    """Where a result was made: the CPU, the mode and torch's settings, the versions that decide the bits."""
    import numpy

    record = {"mode": current(), "cpu": cpu_model(), "cores": os.cpu_count(), "numpy": numpy.__version__}
    state = torch_settings()
    if state is not None:
        import torch

        record.update(torch=torch.__version__, capability=state["capability"], mkl_cbwr=state["mkl_cbwr"])
    return record


def describe(record: dict | None = None) -> str:
    """:func:`machine` (or a recorded one) as one line, for a results table."""
    record = machine() if record is None else record
    torch = (f", torch {record['torch']} (CPU capability {record['capability']}, MKL branch {record['mkl_cbwr']})"
             if "torch" in record else "")
    return f"{record['cpu']}, {record['cores']} cores{torch}, numpy {record['numpy']}; determinism {record['mode']}"
