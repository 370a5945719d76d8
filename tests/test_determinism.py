"""The determinism modes: portable settings take effect before torch computes, are refused after, and are recorded."""

from __future__ import annotations

import json
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("torch")

ROOT = Path(__file__).resolve().parents[1]


def python(code: str, **env: str) -> subprocess.CompletedProcess:
    """``code`` in a fresh Python process whose environment has ``env`` on top (and no determinism settings)."""
    base = {k: v for k, v in os.environ.items()
            if k not in ("MKL_CBWR", "ATEN_CPU_CAPABILITY", "WAREHOUSE_RL_DETERMINISM")}
    return subprocess.run([sys.executable, "-c", code], env={**base, **env}, capture_output=True, text=True,
                          check=False)


def cli(*args: str, **env: str) -> subprocess.CompletedProcess:
    return python(f"import sys; from warehouse_rl.commands.cli import main; sys.exit(main({list(args)!r}))", **env)


def test_portable_takes_effect_before_torch_computes():
    done = python("from warehouse_rl import determinism; determinism.use('portable'); import torch, json; "
                  "print(json.dumps(determinism.machine()))")
    assert done.returncode == 0, done.stderr
    machine = json.loads(done.stdout)
    assert machine["mode"] == "portable" and machine["capability"] == "DEFAULT"
    assert machine["mkl_cbwr"] in ("COMPATIBLE", None)


def test_the_variable_alone_makes_a_process_portable_and_fast_stays_this_cpus():
    code = "import warehouse_rl, torch; from warehouse_rl import determinism; print(determinism.current())"
    assert python(code, WAREHOUSE_RL_DETERMINISM="portable").stdout.split() == ["portable"]
    assert python(code).stdout.split() == ["fast"]


def test_portable_after_torch_has_computed_is_refused_with_the_fix():
    done = python("import torch; torch.ones(8).sum(); from warehouse_rl import determinism; "
                  "determinism.use('portable')")
    assert done.returncode != 0
    assert "DeterminismError" in done.stderr and "set WAREHOUSE_RL_DETERMINISM=portable before starting Python" \
        in done.stderr


def test_a_learner_asked_to_be_portable_refuses_this_cpus_kernels():
    done = python("import torch; torch.ones(8).sum(); import os; os.environ['WAREHOUSE_RL_DETERMINISM'] = "
                  "'portable'; import warehouse_env; from warehouse_rl.algorithms.dqn import DQNLearner; "
                  "DQNLearner(warehouse_env.env(warehouse_env.paper_case(3)))")
    assert "DeterminismError: determinism mode 'portable' was asked for, but torch computes with CPU capability" \
        in done.stderr


def test_a_clashing_setting_and_a_bad_mode_are_one_line_errors(tmp_path):
    clash = cli("--determinism", "portable", "plan", "--case", "1", MKL_CBWR="AVX2")
    assert clash.returncode == 2
    assert clash.stderr.strip() == ("warehouse-rl plan: error: portable determinism needs MKL_CBWR=COMPATIBLE, "
                                    "ATEN_CPU_CAPABILITY=default, but the environment sets MKL_CBWR=AVX2: unset "
                                    "it or choose the fast mode")
    bad = cli("plan", "--case", "1", WAREHOUSE_RL_DETERMINISM="exact")
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1
    assert "WAREHOUSE_RL_DETERMINISM='exact' is not a determinism mode: set it to one of fast, portable" in bad.stderr


def test_a_run_records_its_mode_and_resumes_only_in_it(tmp_path):
    run = str(tmp_path / "run")
    first = cli("--determinism", "portable", "train", "--algo", "dqn", "--case", "3", "--episodes", "2",
                "--max-cycles", "20", "--quiet", "--out", run)
    assert first.returncode == 0, first.stderr
    machine = json.loads((tmp_path / "run" / "config.json").read_text())["machine"]
    assert machine["mode"] == "portable" and machine["capability"] == "DEFAULT" and machine["cpu"]
    refused = cli("train", "--resume", "--episodes", "1", "--out", run)
    assert refused.returncode == 2 and len(refused.stderr.strip().splitlines()) == 1
    assert ("began in determinism mode 'portable' and this process computes in 'fast': resume it with "
            "warehouse-rl --determinism portable train --resume") in refused.stderr
    again = cli("--determinism", "portable", "train", "--resume", "--episodes", "1", "--quiet", "--out", run)
    assert again.returncode == 0, again.stderr


def lowered_cpu() -> dict[str, str]:
    """The environment of ``make test-lowered-cpu``, read from the Makefile."""
    line = next(line for line in (ROOT / "Makefile").read_text().splitlines() if line.startswith("LOWERED_CPU :="))
    return dict(word.split("=", 1) for word in shlex.split(line.split(":=", 1)[1]))


def test_the_lowered_cpu_settings_take_effect():
    settings = lowered_cpu()
    assert {"ATEN_CPU_CAPABILITY", "NPY_DISABLE_CPU_FEATURES", "GLIBC_TUNABLES"} <= set(settings)
    done = python("import json, torch; from numpy._core._multiarray_umath import __cpu_features__ as f; "
                  "print(json.dumps([torch.backends.cpu.get_cpu_capability(), sorted(k for k, v in f.items() if v)]))",
                  **settings)
    assert done.returncode == 0, done.stderr
    capability, numpy_features = json.loads(done.stdout)
    assert capability == "DEFAULT"
    assert not {"X86_V3", "X86_V4", "AVX512F"} & set(numpy_features)
    loader = Path("/lib64/ld-linux-x86-64.so.2")
    if loader.exists():
        diagnostics = subprocess.run([str(loader), "--list-diagnostics"], env={**os.environ, **settings},
                                     capture_output=True, text=True, check=False).stdout
        found = re.search(r"^dl_hwcaps_subdirs_active=(0x[0-9a-f]+)", diagnostics, re.M)
        if found:  # glibc's x86-64-v3 (AVX2, FMA) libraries and functions are off: bit 0 of v4, v3, v2 is v4's
            assert int(found.group(1), 16) & 0b011 == 0


def test_the_determinism_page_runs(tmp_path):
    """Each python block of docs/determinism.md in a fresh process; its shell block in a fresh folder."""
    page = (ROOT / "docs" / "determinism.md").read_text()
    for code in re.findall(r"^```python\n(.*?)^```$", page, re.S | re.M):
        done = python(code)
        assert done.returncode == 0, done.stderr
        assert "determinism portable" in done.stdout
    (shell,) = [block for block in re.findall(r"^```bash\n(.*?)^```$", page, re.S | re.M) if "cmp runs/" in block]
    base = {k: v for k, v in os.environ.items() if k not in ("MKL_CBWR", "ATEN_CPU_CAPABILITY")}
    done = subprocess.run(["bash", "-euc", shell], cwd=tmp_path, capture_output=True, text=True, check=False,
                          env={**base, "PATH": f"{Path(sys.executable).parent}:{os.environ['PATH']}"})
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip().endswith("the same bits")


def test_the_cost_benchmark_runs_each_setting_and_reads_the_bits(load_benchmark, capsys):
    bench = load_benchmark("determinism")
    bench.main(["--repeats", "1", "--scale", "0.02", "--workloads", "q-case2"])
    out = capsys.readouterr().out
    rows = [line for line in out.splitlines() if line.startswith("| tabular Q-learning")]
    assert [row.split(" | ")[1] for row in rows] == list(bench.SETTINGS)
    assert all(row.endswith("| as fast |") for row in rows[1:]), rows  # numpy's exact arithmetic: the same bits
    with pytest.raises(SystemExit):
        bench.main(["--workloads", "sat-solver"])
