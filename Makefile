# The two commands of the README: `make demo` and `make test`. Both build .venv from the
# pinned lock files first, so a fresh Debian/Ubuntu machine with Python 3.11+ needs
# nothing else.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: venv demo test lint typecheck unit clean

$(STAMP): requirements.lock requirements-dev.lock requirements-distributed.lock setup.py setup.cfg package.xml \
		omni_humanoid_tools/node_registry.py
	@$(PYTHON) -c 'import sys; sys.exit(0 if sys.version_info >= (3, 11) else "Python 3.11+ is required")'
	@$(PYTHON) -m venv $(VENV) || { echo "python3 -m venv failed: on Debian/Ubuntu run 'apt-get install python3-venv'"; exit 1; }
	$(BIN)/pip install --quiet -r requirements.lock -r requirements-dev.lock \
		-r requirements-distributed.lock
	# compat: the checkout itself is on sys.path, so a package added later is found without a reinstall.
	$(BIN)/pip install --quiet --no-deps --no-build-isolation -e . --config-settings editable_mode=compat
	# ament index: share/ and lib/omni_humanoid under the venv, so `ros2 run omni_humanoid NODE`
	# works with AMENT_PREFIX_PATH=$(CURDIR)/$(VENV) (omni_humanoid_tools/harness/ament_index.py).
	$(BIN)/python -m omni_humanoid_tools.harness.ament_index $(VENV)
	@touch $(STAMP)

venv: $(STAMP)

demo: $(STAMP)
	$(BIN)/omni-humanoid run config/scenarios/four_points.yaml --out bags --lockstep --rtf 0

lint: $(STAMP)
	$(BIN)/ruff check .

typecheck: $(STAMP)
	$(BIN)/mypy

unit: $(STAMP)
	$(BIN)/pytest

test: lint typecheck unit

clean:
	rm -rf $(VENV) build install log *.egg-info
