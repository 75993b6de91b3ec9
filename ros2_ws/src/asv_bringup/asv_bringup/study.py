"""The learning study (asv_learner.study) with a mission preset: R replicates ROS-free.

``./asv run asv_bringup.study`` (console script ``study``: ``ros2 run asv_bringup study``).

A preset (``asv_bringup/config/presets/<name>.yaml``, what ``./asv mission --preset`` runs) is
resolved by the mission's own resolver (``asv_bringup.resolution.resolve``): the learner's
settings (estimator, updates, step rule, evaluation seeds, base seed), the simulator's and
controller's files and the learner's theta_0 become the study's. asv_learner may not import
asv_bringup, hence this thin command here; every other option is asv_learner.study's.

    ./asv run asv_bringup.study --preset parameter_space --replicates 5 --out runs/study/ps
    ./asv run asv_bringup.study --preset parameter_space --replicates 5 \
        --scenario ros2_ws/src/asv_model/asv_model/config/scenario_sea_state.yaml --out DIR
    ./asv run asv_bringup.study --preset parameter_space --method cma_es --replicates 3 --out DIR
    ./asv run asv_bringup.study --preset paper --replicates 5 --out DIR   # the paper's LSTD-DPG
"""

from __future__ import annotations

import argparse
import sys

from asv_bringup.params_file import read_params_file
from asv_bringup.presets import preset_names, preset_path
from asv_bringup.resolution import resolve
from asv_common.config_io import ConfigError
from asv_learner.rollout import RolloutSetup
from asv_learner.study import main as study_main
from asv_mpc_controller.theta import THETA

PRESETS = ", ".join(preset_names())


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0], add_help=False)
    ap.add_argument("--preset", required=True, help="mission preset name (e.g. paper)")
    given = sys.argv[1:] if argv is None else argv
    if {"-h", "--help"} & set(given):
        print(f"{ap.format_usage().strip()} [the study's options below]\n  --preset: {PRESETS}\n")
        study_main(["--help"])
        return
    args, rest = ap.parse_known_args(given)
    try:
        path = preset_path(args.preset)
        res = resolve(read_params_file(path), base=path.parent, run_specific={}, inputs_dir=None)
    except ConfigError as exc:  # a bad preset: one line, no traceback
        raise SystemExit(f"study: {exc}") from None
    sim, ctl = res.simulator, res.controller
    for name in ("scenario_file", "vessel_file"):
        if getattr(sim, name) != getattr(ctl, name):
            raise SystemExit(
                f"preset {args.preset}: simulator and controller {name} differ "
                f"({getattr(sim, name)} against {getattr(ctl, name)}): the ROS-free study runs "
                "one model for both"
            )
    setup = RolloutSetup(
        vessel_file=sim.vessel_file, scenario_file=sim.scenario_file, mpc_file=ctl.mpc_file
    )
    theta_0 = THETA.from_parameters(res.params["asv_learner"]).tolist()  # the learner's
    print(f"preset {args.preset} ({path}): {res.learner}", flush=True)
    study_main(
        rest,
        learner=res.learner,
        setup=setup,
        theta_0=theta_0,
        command=["asv_bringup.study", "--preset", args.preset, *rest],
    )


if __name__ == "__main__":
    main(sys.argv[1:])
