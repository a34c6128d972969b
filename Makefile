# Two entry points (README): `make run` and `make test`. Both (re)build .venv when the pinned
# requirements or a package's setup files change, and are quick when nothing changed.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.ftx8-installed
PKG_FILES := $(wildcard src/*/setup.py src/*/setup.cfg src/*/package.xml)

JIT_STAMP := $(VENV)/.ftx8-jit
# quaternion.py: plain Python compiled into the attitude kernel (njit(yaw_from_xyzw))
SRC_PY := $(shell grep -rl --include='*.py' '@njit' src) src/ftx8_interfaces_py/ftx8_interfaces_py/quaternion.py

.PHONY: setup jit run test test-fast bench reproduce clean

$(STAMP): requirements.txt $(PKG_FILES)
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	@# pip < 24 installs editable packages without a pyproject.toml through the legacy
	@# `setup.py develop`, which the current setuptools rejects on ament_python's setup.cfg
	@echo "setting up $(VENV): the pinned requirements.txt and the three packages (editable)"
	@$(PY) -m pip install -q --disable-pip-version-check "pip>=25" 2>&1 | grep -v "^WARNING: Location" || true
	@$(PY) -m pip install -q --disable-pip-version-check -r requirements.txt 2>&1 | grep -v "^WARNING: Location" || true
	@# PYTHONWARNINGS: setuptools' editable_wheel prints a BuildBackendWarning box per package
	@# ("folders with the same name as your package"), which is what src/ layouts are for
	@PYTHONWARNINGS=ignore $(PY) -m pip install -q --disable-pip-version-check --no-deps --no-build-isolation \
		-e src/ftx8_sim -e src/ftx8_control -e src/ftx8_interfaces_py 2>&1 | grep -v "^WARNING: Location" || true
	@$(PY) -c "import rclpy, numpy, scipy, yaml, mcap, ftx8_sim, ftx8_control, ftx8_interfaces_py"
	@touch $(STAMP)

setup: $(STAMP)

# The compiled numerical core (numba, cache=True): compiled once into src/**/__pycache__ whenever a
# source file changed (the cache is cleared first: numba checks only the defining file of a
# kernel), so test processes and nodes load machine code instead of compiling (scripts/warm_jit.py).
$(JIT_STAMP): $(STAMP) $(SRC_PY)
	$(PY) scripts/warm_jit.py
	@touch $(JIT_STAMP)

jit: $(JIT_STAMP)

# Default scenario (y_b contact, adaptive admittance, alpha = 1) through the ROS 2 node graph,
# recorded into a fresh bag folder; prints the metrics beside the paper's.
RUN_BAG := bags/run-$(shell date +%Y%m%d-%H%M%S)
run: $(STAMP) $(JIT_STAMP)
	@mkdir -p bags
	@echo "recording this run into $(RUN_BAG)"
	$(PY) scripts/launch.py --scenario yb --controller aa --alpha 1.0 --record $(RUN_BAG)
	@echo "bag: $(RUN_BAG); to look at it:"
	@echo "  $(PY) scripts/bag.py info $(RUN_BAG)"
	@echo "  $(PY) scripts/plot.py $(RUN_BAG) --paper -o $(RUN_BAG)-figs"

# Everything: the unit tier spread over both cores, the graph tier (real DDS) in turn on one of them
# beside it (test/conftest.py). test-fast: the unit tier only (no DDS).
test: $(STAMP) $(JIT_STAMP)
	$(PY) -m pytest -q -n 2 --dist loadgroup test

test-fast: $(STAMP) $(JIT_STAMP)
	$(PY) -m pytest -q -n 2 -m unit test

bench: $(STAMP) $(JIT_STAMP)
	for b in scripts/bench/bench_*.py; do echo "== $$b"; $(PY) $$b || exit 1; done

reproduce: $(STAMP) $(JIT_STAMP)
	$(PY) scripts/reproduce.py --out results

clean:
	rm -rf $(VENV) results
	find src -name '*.nbi' -o -name '*.nbc' | xargs rm -f
