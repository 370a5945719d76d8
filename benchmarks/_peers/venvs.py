"""The peers' own virtual environments and worker processes, for ``benchmarks/env_throughput.py`` and ``batch_throughput.py``.

Each peer is installed once into ``.bench_venvs/<name>`` with its pinned
requirements (:data:`PEERS`, :data:`BATCH_PEERS`) and measured by a worker
script of this folder, which answers one JSON request a line.
"""

from __future__ import annotations

import json
import subprocess
import sys
import venv
from pathlib import Path

PEERS_DIR = Path(__file__).resolve().parent
VENVS_DIR = PEERS_DIR.parent.parent / ".bench_venvs"
PEERS = {
    "pogema": {
        "requirements": ["pogema==1.4.0", "pettingzoo"],
        "worker": "pogema_worker.py",
        "columns": ("pogema-pettingzoo", "pogema-native"),
    },
    "rware": {
        "requirements": ["rware==2.0.0"],
        "worker": "rware_worker.py",
        "columns": ("rware",),
    },
}
BATCH_PEERS = {
    "jumanji": {
        "requirements": ["jumanji==1.1.2", "jax==0.10.2", "jaxlib==0.10.2", "dm-tree"],
        "worker": "jumanji_worker.py",
    },
}
"""Peers that only ``benchmarks/batch_throughput.py`` measures (batched envs), set up like ``PEERS``."""



def peer_python(name: str) -> Path:
    """The interpreter of the peer's own virtual environment, created and installed on first use."""
    spec = {**PEERS, **BATCH_PEERS}[name]
    home = VENVS_DIR / name
    python = home / "bin" / "python"
    stamp = home / ".installed"
    wanted = " ".join(spec["requirements"])
    if stamp.exists() and stamp.read_text() == wanted and python.exists():
        return python
    print(f"setting up {home} ({wanted}); this happens once", file=sys.stderr)
    venv.EnvBuilder(with_pip=True, clear=True).create(home)
    done = subprocess.run([str(python), "-m", "pip", "install", "--quiet", *spec["requirements"]],
                          capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(
            f"pip could not install {wanted} into {home}:\n{done.stderr[-2000:]}\n"
            "check the network/package index, or run with --skip-peers"
        )
    stamp.write_text(wanted)
    return python


class PeerWorker:
    """A peer's worker process in its own venv, answering one measurement request at a time."""

    def __init__(self, name: str, python: Path, stderr):
        self.name = name
        self._stderr = stderr
        self._process = subprocess.Popen(
            [str(python), str(PEERS_DIR / {**PEERS, **BATCH_PEERS}[name]["worker"])], stdin=subprocess.PIPE,
            stdout=subprocess.PIPE, stderr=self._stderr, text=True,
        )

    def measure(self, case, seconds: float, warmup: float, seed: int) -> list[dict]:
        """Time this peer's columns on ``case`` (an ``env_throughput.Case``, whose attribute named after the
        peer is its config); return the worker's result dicts."""
        request = {"case": {"name": case.name, **getattr(case, self.name)}, "seconds": seconds,
                   "warmup": warmup, "seed": seed}
        self._process.stdin.write(json.dumps(request) + "\n")
        self._process.stdin.flush()
        answer = self._process.stdout.readline()
        if not answer:
            self._stderr.seek(0)
            raise RuntimeError(f"the {self.name} worker died (exit {self._process.wait()}):\n"
                               f"{self._stderr.read()[-2000:]}")
        return json.loads(answer)

    def close(self) -> None:
        """End the worker (it exits when its stdin closes)."""
        self._process.stdin.close()
        self._process.wait()

