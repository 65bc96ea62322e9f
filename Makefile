# Two commands on a fresh machine: `make demo` and `make test`. Each creates .venv and
# installs what it needs once; the stamp file makes a second run skip the install.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
# Extras to install: CI adds `robot` (the NAOqi bridge's libqi) so its tests run there too.
EXTRAS ?= dev
comma := ,
STAMP := $(VENV)/.installed-$(subst $(comma),-,$(EXTRAS))
# A CPU wheel of this torch is on the project's machines; an unpinned torch would pull a
# multi-GB CUDA build. The package itself only asks for a range.
TORCH_PIN ?= torch==2.13.0

.PHONY: demo test test-fast lint docs bench clean-venv

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install "$(TORCH_PIN)"
	$(PY) -m pip install -e ".[$(EXTRAS)]"
	touch $(STAMP)

demo: $(STAMP)
	$(PY) examples/demo.py

# Both cores (pytest-xdist): every test is independent of the others' order and process. Then
# the docstrings' examples (modules whose extra is absent are skipped by conftest.py).
test: $(STAMP)
	$(PY) -m pytest -q -ra -n 2
	$(PY) -m pytest -q -ra --doctest-modules hri_envs predictors agents

# The edit-test loop: everything but the tests marked slow, in under a minute.
test-fast: $(STAMP)
	$(PY) -m pytest -q -ra -n 2 -m "not slow"

lint: $(STAMP)
	$(PY) -m ruff check .
	$(PY) -m ruff format --check .
	$(PY) -m mypy hri_envs predictors agents
	$(MAKE) docs

# The site: warnings are errors and every cross-reference must resolve (-W -n). -E rereads every
# page, so that the pages generated from the registry and the docstrings are never stale.
docs: $(STAMP)
	MPLBACKEND=Agg $(PY) -m sphinx -b html -W -n --keep-going -E -q docs docs/_build/html

bench: $(STAMP)
	$(PY) benchmarks/env_step.py

clean-venv:
	rm -rf $(VENV)
