# cop_balance: `make demo` runs the paper's scenario through the ROS 2 nodes, `make test` runs
# the whole test suite, `make test-fast` its fast tier. All create .venv/ with the pinned
# dependencies first.
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp
PACKAGES := cop_balance_msgs_py cop_balance_sim cop_balance_controller cop_balance_tools

.PHONY: demo test test-fast bench venv clean

venv: $(STAMP)

$(STAMP): Makefile requirements.txt constraints.txt \
		$(foreach p,$(PACKAGES),$(p)/setup.py $(p)/setup.cfg $(p)/package.xml)
	@$(PYTHON) -c 'import sys; sys.exit(0 if sys.version_info >= (3, 11) else "Python >= 3.11 is needed, found " + sys.version)'
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --disable-pip-version-check -c constraints.txt -r requirements.txt
	$(PY) -m pip install --quiet --disable-pip-version-check --no-deps --no-build-isolation \
		$(foreach p,$(PACKAGES),-e ./$(p))
	@# setup.cfg's ament layout (script_dir=$$base/lib/<pkg>, what `ros2 run` needs) also puts
	@# the editable install's console scripts in .venv/lib/<pkg>/: link them into .venv/bin/.
	@for p in $(PACKAGES); do for exe in $(VENV)/lib/$$p/*; do \
		if [ -f "$$exe" ]; then ln -sf "../lib/$$p/$${exe##*/}" $(VENV)/bin/; fi; done; done
	touch $(STAMP)

demo: $(STAMP)
	rm -rf out/demo
	$(VENV)/bin/cop-balance run --out out/demo
	$(VENV)/bin/cop-balance animate out/demo/bag -o out/demo/robot.gif

test: $(STAMP)
	$(PY) -m pytest tests

# Unit, model and in-process node tests and one end-to-end run (pytest.ini, tests/conftest.py).
test-fast: $(STAMP)
	$(PY) -m pytest tests -m "not e2e or smoke"

bench: $(STAMP)
	$(PY) bench/bench.py

clean:
	rm -rf $(VENV) out build install log
