# rlc — set-up and entry points. Every target creates .venv on first use.
PYTHON ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
# The simulated Franka arm pins other numpy and MuJoCo versions than rlc: it gets an environment of its own.
SIM_VENV := .venv-franka-sim
SIM_STAMP := $(SIM_VENV)/.installed
SIM_MODEL := $(SIM_VENV)/model/fr3_arm.xml

.PHONY: run test bench clean franka-sim bytecode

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

# rlc's own bytecode, compiled ahead: where PYTHONDONTWRITEBYTECODE is set (as in many containers) Python would
# otherwise compile every rlc module from source in every command (0.06 s of `rlc run`, 0.17 s of CPU with its
# figure worker). Up-to-date files are skipped; an edited one is compiled again here.
bytecode: $(STAMP)
	$(BIN)/python -m compileall -q src

run: $(STAMP) bytecode
	$(BIN)/rlc run --out runs/paper --overwrite

test: $(STAMP) $(SIM_STAMP) bytecode
	$(BIN)/python -m pytest -q -n 2 --dist loadfile -m "not arm"
	$(BIN)/python -m pytest -q -m arm

bench: $(STAMP) bytecode
	$(BIN)/python benchmarks/bench_loop.py
	$(BIN)/python benchmarks/bench_panda.py
	$(BIN)/python benchmarks/bench_sweep.py
	$(BIN)/python benchmarks/bench_run.py

clean:
	rm -rf $(VENV) $(SIM_VENV) runs build src/*.egg-info
