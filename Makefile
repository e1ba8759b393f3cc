# Two entry points on a fresh machine: `make demo` and `make test`.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: demo test lint bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[all,test]'
	touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/sensorless run scenarios/paper_2r.toml --out out/paper_2r

test: $(STAMP)
	$(VENV)/bin/ruff check src tests benchmarks scenarios studies
	$(VENV)/bin/ruff format --check src tests benchmarks scenarios studies
	$(VENV)/bin/mypy
	$(PY) -m pytest

bench: $(STAMP)
	$(PY) benchmarks/bench_paper_2r.py
	$(PY) benchmarks/bench_observer_panda.py
	$(PY) benchmarks/bench_mujoco_panda.py
	$(PY) benchmarks/bench_offline_ur10e.py
	$(PY) benchmarks/bench_monitor_ur10e.py

clean:
	rm -rf $(VENV) out
