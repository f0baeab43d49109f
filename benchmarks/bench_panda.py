"""Per-sample cost of the Panda loop on MuJoCo, with its parts, against the bare ``mj_step`` in the same run.

Parts, in microseconds per 1 ms sample: the partition's ``A(x̄)`` (n + 1 Pinocchio regressor calls and the base
parameter selection; ``partition_over_bare_regressor_calls`` is its ratio to n + 1 bare
``computeJointTorqueRegressor`` calls timed in the same run, target ≤ 2), the controller step (``OnlineController.step``: σ, A, bounds and the compiled RLC law),
the plant (``MuJoCoArm.advance``: two MuJoCo sub-steps with the held input) and the whole loop as
``simulate`` runs it (with its logging), for RLC (``panda_rlc_loop_us``) and for PD feedback with the same gains
(``panda_pd_loop_us``: the PD law needs no regressor, so the loop computes none). Written into
``benchmarks/results.json`` under ``"panda_loop"``.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin

from rlc import OnlineController, simulate
from rlc.atomic import write_text
from rlc.experiments.build import build_case
from rlc.experiments.schema import load
from rlc.sim.keep import KEEP_NONE

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent


def per_call_us(function, repeats: int = 3000) -> float:
    """Best-of-3 mean time of ``function()`` in µs."""
    function()
    best = np.inf
    for _ in range(3):
        start = time.perf_counter()
        for _ in range(repeats):
            function()
        best = min(best, (time.perf_counter() - start) / repeats * 1e6)
    return float(best)


def main() -> None:
    experiment = load(ROOT / "examples" / "panda_mujoco.toml")
    case = experiment.cases["rlc"]
    setup = build_case("rlc", case, seed=0)
    plant, partition = setup.plant, setup.partition
    n = plant.n_channels
    controller = OnlineController(setup.controller, partition, n_samples=setup.n_samples,
                                  sample_period=setup.options.sample_period, trajectory=setup.trajectory)
    x = controller.reference[100, : 2 * n].copy()
    a = np.zeros((n, partition.n_learned))
    params = partition.kernel_params()
    u = np.zeros(n)

    def controller_step():
        controller.begin_period()
        controller.step(0.0, x)

    parts = {
        "partition_us": per_call_us(lambda: partition.kernel_regressor(0.0, x, params, a)),
        "controller_step_us": per_call_us(controller_step),
        "mujoco_advance_us": per_call_us(lambda: plant.advance(0.0, x, u, sample_period=1e-3,
                                                              substeps=setup.options.substeps)),
        "bare_mj_step_us": per_call_us(lambda: mujoco.mj_step(plant.mj_model, plant.mj_data)),
    }
    model, data = partition.model, partition.model.createData()
    q, qdot = x[:n].copy(), x[n:].copy()
    parts["bare_regressor_us"] = per_call_us(lambda: pin.computeJointTorqueRegressor(model, data, q, qdot, qdot))
    def loop_us(name: str) -> float:
        case_setup = setup if name == "rlc" else build_case(name, experiment.cases[name], seed=0)
        simulate(case_setup.plant, case_setup.partition, case_setup.trajectory, iterations=1,  # compile, load
                 **{**case_setup.simulate_kwargs(), "keep": KEEP_NONE})
        periods = 2
        start = time.perf_counter()
        simulate(case_setup.plant, case_setup.partition, case_setup.trajectory, iterations=periods,
                 **{**case_setup.simulate_kwargs(), "keep": KEEP_NONE})
        return (time.perf_counter() - start) / (periods * case_setup.n_samples) * 1e6

    rlc_us, pd_us = loop_us("rlc"), loop_us("pd")
    section = {
        **parts,
        "loop_us": rlc_us,
        "panda_rlc_loop_us": rlc_us,
        "panda_pd_loop_us": pd_us,
        "controller_without_partition_us": parts["controller_step_us"] - parts["partition_us"],
        "loop_over_bare_mj_step": rlc_us / parts["bare_mj_step_us"],
        "partition_over_bare_regressor_calls": parts["partition_us"] / ((n + 1) * parts["bare_regressor_us"]),
        "substeps": setup.options.substeps,
        "n_learned": partition.n_learned,
        "dof": n,
    }
    path = HERE / "results.json"
    results = json.loads(path.read_text()) if path.exists() else {}
    results["panda_loop"] = section
    write_text(path, json.dumps(results, indent=2) + "\n")
    for key, value in section.items():
        print(f"{key:34s} {value}")


if __name__ == "__main__":
    main()
