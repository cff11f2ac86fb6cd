# One command sets everything up and flies; another sets up and runs the tests.
#
# What `make fly` and `make test` install is locked: uv.lock (uv's universal
# lock file, every package pinned with its hashes) installed by uv, itself
# pinned by hash in requirements-uv.txt. `make test-latest` installs the newest
# releases instead, in .venv-latest, and runs the same suite: a library
# release that breaks us shows up there as a named failure first.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
UV     := .uv/bin/uv
PYTEST := -m pytest -q -n auto --maxprocesses 8 --dist worksteal

.PHONY: fly test test-latest lock bench fuzz clean

$(UV): requirements-uv.txt
	$(PYTHON) -m venv .uv
	.uv/bin/pip install --quiet --require-hashes -r requirements-uv.txt
	touch $(UV)

$(STAMP): pyproject.toml uv.lock $(UV)
	$(UV) sync --quiet --locked --extra test --python $(PYTHON)
	touch $(STAMP)

fly: $(STAMP)
	$(BIN)/sitl fly missions/square.waypoints

test: $(STAMP)
	$(BIN)/python $(PYTEST)

test-latest: $(UV)
	rm -rf .venv-latest
	$(UV) venv --quiet --python $(PYTHON) .venv-latest
	$(UV) pip install --quiet --python .venv-latest --upgrade --refresh -e '.[test]'
	$(UV) pip freeze --python .venv-latest | grep -i -E '^(numpy|scipy|control|pymavlink|pytest|mavsdk|mavproxy)=='
	.venv-latest/bin/python $(PYTEST)

lock: $(UV)
	$(UV) lock --upgrade

# Coverage-guided fuzzing of the FCC's input paths (fuzz/): every target for SECONDS each.
SECONDS ?= 60
fuzz: $(STAMP)
	for t in mavlink messages signing hil; do $(BIN)/python -m fuzz.run $$t --seconds $(SECONDS) || exit 1; done

bench: $(STAMP)
	$(BIN)/python benchmarks/lockstep_speed.py

clean:
	rm -rf $(VENV) .venv-latest .uv runs state
