# hydrosim: set-up, the main job, tests and benchmarks. `make demo` and `make test` are the quick start.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
# the exact versions set-up installs (the ones the committed figures describe); `make lock` writes it
LOCK := requirements/lock.txt

.PHONY: setup demo test check bench lint clean lock test-newest test-oldest

$(STAMP): pyproject.toml $(LOCK)
	$(PY) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -c $(LOCK) -e '.[dev]'
	@# compile the pipeline once now (tens of seconds, said on one line), so that runs start warm
	$(BIN)/python -m hydrosim.precompile
	touch $(STAMP)

setup: $(STAMP)

demo: $(STAMP)
	$(BIN)/hydrosim run scenarios/three_joint_demo.toml --force

test: $(STAMP)
	$(BIN)/python -m pytest -q

# the quick subset for development (under a minute): everything but the tests marked slow
check: $(STAMP)
	$(BIN)/python -m pytest -q -m "not slow"

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_closed_loop.py

lint: $(STAMP)
	$(BIN)/ruff check .

# the lock: resolve pyproject.toml's ranges to today's newest releases in a scratch environment
lock:
	rm -rf .venv-lock
	$(PY) -m venv .venv-lock
	.venv-lock/bin/python -m pip install --quiet --upgrade pip
	.venv-lock/bin/python -m pip install --quiet -e '.[dev]'
	(echo "# pip constraints: the exact versions 'make setup' installs (written by 'make lock' on $$(date -u +%F))"; \
	 .venv-lock/bin/python -m pip freeze --exclude-editable | grep -v '^-e ') > $(LOCK)
	rm -rf .venv-lock

# the quick suite on the newest releases the ranges admit (not the lock), to see a break before a user does
test-newest:
	rm -rf .venv-newest
	$(PY) -m venv .venv-newest
	.venv-newest/bin/python -m pip install --quiet --upgrade pip
	.venv-newest/bin/python -m pip install --quiet --upgrade -e '.[dev]'
	HYDROSIM_CACHE_DIR=$(CURDIR)/.venv-newest/cache .venv-newest/bin/python -m pytest -q -m "not slow" -p no:cacheprovider

# the quick suite on the lowest versions the ranges admit (requirements/oldest.txt)
test-oldest:
	rm -rf .venv-oldest
	$(PY) -m venv .venv-oldest
	.venv-oldest/bin/python -m pip install --quiet --upgrade pip
	.venv-oldest/bin/python -m pip install --quiet -c requirements/oldest.txt -e '.[dev]'
	HYDROSIM_CACHE_DIR=$(CURDIR)/.venv-oldest/cache .venv-oldest/bin/python -m pytest -q -m "not slow" -p no:cacheprovider

clean:
	rm -rf runs .pytest_cache
