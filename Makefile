# `make reproduce` and `make test` do all the set-up on a fresh clone.
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: install test test-lowered-cpu reproduce lint docs

$(STAMP): pyproject.toml
	python3 -m venv $(VENV)
	$(PY) -m pip install --quiet torch==2.13.0
	$(PY) -m pip install --quiet -e ".[all]"
	touch $(STAMP)

install: $(STAMP)

test: $(STAMP)
	SDL_VIDEODRIVER=dummy $(PY) -m pytest -n 2 -q

# A CPU turned down as far as each library lets us (x86-64-v2: no AVX, AVX2, FMA or AVX-512 in torch's
# kernels, numpy's and glibc's): the tests of results that claim the same bits on any x86-64 CPU, run again.
LOWERED_CPU := ATEN_CPU_CAPABILITY=default NPY_DISABLE_CPU_FEATURES="X86_V3 X86_V4" MKL_ENABLE_INSTRUCTIONS=SSE4_2 DNNL_MAX_CPU_ISA=SSE41 GLIBC_TUNABLES=glibc.cpu.hwcaps=-AVX2,-FMA,-AVX,-AVX512F NUMBA_CPU_NAME=generic

test-lowered-cpu: $(STAMP)
	$(LOWERED_CPU) SDL_VIDEODRIVER=dummy $(PY) -m pytest -n 2 -q tests/test_log_fixtures.py \
		tests/test_shared_fixtures.py tests/test_results_docs.py tests/test_determinism.py

reproduce: $(STAMP)
	$(VENV)/bin/warehouse-rl reproduce --preset paper,report,tuned --out results/reproduce --resume

lint: $(STAMP)
	$(VENV)/bin/ruff check .

docs: $(STAMP)
	$(PY) -m pip install --quiet -e ".[docs]"
	NO_MKDOCS_2_WARNING=1 $(VENV)/bin/mkdocs build --strict
