# rlc — set-up and entry points. Every target creates .venv on first use.
PYTHON ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
# The simulated Franka arm pins other numpy and MuJoCo versions than rlc: it gets an environment of its own.
SIM_VENV := .venv-franka-sim
SIM_STAMP := $(SIM_VENV)/.installed
SIM_MODEL := $(SIM_VENV)/model/fr3_arm.xml

.PHONY: run test bench clean franka-sim

$(STAMP): pyproject.toml
	@command -v $(PYTHON) >/dev/null 2>&1 || { echo "$(PYTHON) not found; set PYTHON=..." >&2; exit 2; }
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test,robots,franka,sweep]'
	touch $(STAMP)

$(SIM_STAMP): tools/franka_sim/requirements.txt tools/franka_sim/prepare_model.py
	@command -v $(PYTHON) >/dev/null 2>&1 || { echo "$(PYTHON) not found; set PYTHON=..." >&2; exit 2; }
	$(PYTHON) -m venv $(SIM_VENV)
	$(SIM_VENV)/bin/python -m pip install --quiet --upgrade pip
	$(SIM_VENV)/bin/python -m pip install --quiet -r tools/franka_sim/requirements.txt
	$(SIM_VENV)/bin/python tools/franka_sim/prepare_model.py --out-dir $(SIM_VENV)/model
	touch $(SIM_STAMP)

# The simulated FR3 on 127.0.0.1:1337 in the foreground until Ctrl-C (for `rlc robot run ... --host 127.0.0.1`).
franka-sim: $(SIM_STAMP)
	$(SIM_VENV)/bin/python tools/franka_sim/serve.py --model $(SIM_MODEL)

run: $(STAMP)
	$(BIN)/rlc run --out runs/paper --overwrite

test: $(STAMP) $(SIM_STAMP)
	$(BIN)/python -m pytest -q -n 2 --dist loadfile -m "not arm"
	$(BIN)/python -m pytest -q -m arm

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_loop.py
	$(BIN)/python benchmarks/bench_panda.py
	$(BIN)/python benchmarks/bench_sweep.py
	$(BIN)/python benchmarks/bench_run.py

clean:
	rm -rf $(VENV) $(SIM_VENV) runs build src/*.egg-info
