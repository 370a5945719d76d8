# `make reproduce` and `make test` do all the set-up on a fresh clone.
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: install test reproduce lint bench docs

$(STAMP): pyproject.toml
	python3 -m venv $(VENV)
	$(PY) -m pip install --quiet torch==2.13.0
	$(PY) -m pip install --quiet -e ".[all]"
	touch $(STAMP)

install: $(STAMP)

test: $(STAMP)
	SDL_VIDEODRIVER=dummy $(PY) -m pytest -n 2 -q

reproduce: $(STAMP)
	$(VENV)/bin/warehouse-rl reproduce --preset paper,report,tuned --out results/reproduce --resume

lint: $(STAMP)
	$(VENV)/bin/ruff check .

docs: $(STAMP)
	$(PY) -m pip install --quiet -e ".[docs]"
	NO_MKDOCS_2_WARNING=1 $(VENV)/bin/mkdocs build --strict
