# Two entry points (README): `make run` and `make test`. Both (re)build .venv when the pinned
# requirements or a package's setup files change, and are quick when nothing changed.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.ftx8-installed
PKG_FILES := $(wildcard src/*/setup.py src/*/setup.cfg src/*/package.xml)

.PHONY: setup run test bench reproduce clean

$(STAMP): requirements.txt $(PKG_FILES)
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --disable-pip-version-check -r requirements.txt 2>&1 | grep -v "^WARNING: Location" || true
	$(PY) -m pip install -q --disable-pip-version-check --no-deps --no-build-isolation \
		-e src/ftx8_sim -e src/ftx8_control -e src/ftx8_interfaces_py 2>&1 | grep -v "^WARNING: Location" || true
	$(PY) -c "import rclpy, numpy, scipy, yaml, mcap, ftx8_sim, ftx8_control, ftx8_interfaces_py"
	@touch $(STAMP)

setup: $(STAMP)

# Default scenario: y_b contact, adaptive admittance, alpha = 1.
run: $(STAMP)
	$(PY) scripts/simulate.py --scenario yb --controller aa --alpha 1.0

test: $(STAMP)
	$(PY) -m pytest -q test

bench: $(STAMP)
	for b in scripts/bench_*.py; do echo "== $$b"; $(PY) $$b || exit 1; done

reproduce: $(STAMP)
	$(PY) scripts/reproduce.py --out results

clean:
	rm -rf $(VENV) results
