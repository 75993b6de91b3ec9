"""Compile (or find in the cache) the C code of the shipped MPC formulation.

`./asv setup` runs this when the simulator/MPC sources change, so that no node or test has to
wait ~45 s for the first compilation. Prints the library path and the time it took.
"""

from __future__ import annotations

import sys
import time

from asv_model.scenario import Scenario, load_scenario_config
from asv_model.vessel import load_vessel
from asv_mpc_controller.mpc import MpcSolver
from asv_mpc_controller.mpc_config import load_mpc_config


def main() -> int:
    t0 = time.perf_counter()
    vessel = load_vessel()
    solver = MpcSolver(vessel, Scenario(load_scenario_config(), vessel.radius), load_mpc_config())
    if solver.config.solver.codegen and solver.library is None:
        print(f"MPC code generation failed: {solver.codegen_error}", file=sys.stderr)
        return 1
    print(f"MPC library {solver.library} ready in {time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
