# The two entry points of the README: `make demo` (the paper's scenario) and `make test`.
# Both create .venv with Python 3.11 when it is missing and install the package into it.
PYTHON ?= python3.11
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
# No DDS traffic leaves this machine; tests pick their own ROS_DOMAIN_ID on top of this.
export ROS_AUTOMATIC_DISCOVERY_RANGE ?= LOCALHOST

.PHONY: demo test test-core bench bench-torque-gaps faults lint docs clean

$(STAMP): setup.py setup.cfg constraints.txt
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -c constraints.txt -e '.[ros,solvers,nmpc,campaign,tune,viz,mujoco,test]'
	touch $(STAMP)

# The paper's scenario through the real ROS graph (three processes, lockstep), recorded to
# MCAP, then analysed from the recording alone.
demo: $(STAMP)
	mkdir -p results/paper
	$(BIN)/wmr-launch --config config/paper.yaml --mode lockstep --duration 60 \
		--json results/paper/metrics.json --record results/paper/run.mcap
	$(BIN)/wmr-analyze results/paper/run.mcap --out results/paper --json results/paper/analyzed.json

test: $(STAMP)
	$(BIN)/python -m pytest -q

# The ROS-free tests that take at most a few seconds each (pytest markers ros and slow,
# setup.cfg): what to run while changing the core.
test-core: $(STAMP)
	$(BIN)/python -m pytest -q -m 'not ros and not slow'

# The headless run's speed is measured against this revision (the code before the speed work).
SPEED_REFERENCE ?= c2bd9ca
bench: $(STAMP)
	$(BIN)/wmr-bench --config config/paper.yaml --json results/bench.json --out results/bench \
		--reference $(SPEED_REFERENCE)
	$(BIN)/wmr-campaign-bench --config config/paper.yaml --json results/campaign_bench.json \
		--reference $(SPEED_REFERENCE)

# The torque stream's worst gap in realtime beside two CPU-bound processes, with and without
# real-time priority for the inner loop (docs/benchmarks.md): two 5-minute runs, not in bench.
bench-torque-gaps: $(STAMP)
	$(BIN)/wmr-torque-gap-bench --config config/paper.yaml --duration 300 \
		--json results/torque_gaps.json

# The fault study of docs/faults.md: each fault through the real graph, recorded and measured.
faults: $(STAMP)
	$(BIN)/wmr-fault-study --config config/paper.yaml --json results/faults.json

# The generated parts of README.md and docs/ (diagram, topic, status, parameter and fault-case
# tables; test/test_docs.py fails when one is stale) and the shipped Foxglove layout.
docs: $(STAMP)
	$(BIN)/python -m wmr_dualloop.tools.docs
	$(BIN)/python -m wmr_dualloop.live.layout --write

lint: $(STAMP)
	$(BIN)/python -m flake8 wmr_dualloop test setup.py

clean:
	rm -rf $(VENV) build install log results *.egg-info
