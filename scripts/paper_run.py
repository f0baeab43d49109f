"""The paper's Section 6 experiment: the three modes with the literal law (50 iterations) and the default law
(300 iterations); prints the per-iteration table of max |e| per joint and max |u|."""

from __future__ import annotations

from rlc import RLCGains, SineCubedTrajectory, TwoLinkArm, TwoLinkPartition, simulate, two_link_truth
from rlc.errors import DivergenceError


def main() -> None:
    plant, partition = TwoLinkArm(), TwoLinkPartition.paper()
    trajectories = {"reset": SineCubedTrajectory.paper(), "align": SineCubedTrajectory.paper(),
                    "repetitive": SineCubedTrajectory.paper(periodic_extension=True)}
    for label, gains, iterations in (("paper", RLCGains.paper(), 50), ("default", RLCGains(), 300)):
        for mode, trajectory in trajectories.items():
            try:
                run = simulate(plant, partition, trajectory, gains=gains, mode=mode, iterations=iterations,
                               truth=two_link_truth(plant, partition, trajectory), keep_every=0)
            except DivergenceError as error:
                print(f"  {error}")
                run = error.result
            print(f"\n{label}-{mode}: {gains.learning_law} law, {iterations} iterations")
            print(f"{'iter':>5} {'max|e1| rad':>12} {'max|e2| rad':>12} {'max|u| N·m':>11} {'dE':>11} {'(19) bound':>11}")
            m = run.metrics
            for i in range(run.iterations):
                if i < 10 or i % 10 == 9 or i == run.iterations - 1:
                    e1, e2 = m["max_abs_e"][i]
                    print(f"{i:5d} {e1:12.3e} {e2:12.3e} {m['max_abs_u'][i]:11.3f} {m['dE'][i]:11.3e} "
                          f"{m['dE_bound'][i]:11.3e}")


if __name__ == "__main__":
    main()
