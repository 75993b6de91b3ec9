"""``asv_bringup.study``: the preset front end of asv_learner.study."""

from __future__ import annotations

import pytest

from asv_bringup.presets import preset_names
from asv_bringup.study import main


def test_help__names_the_presets_and_the_study_options(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:  # the study's argparse ends its help with exit 0
        main(["--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert "--preset PRESET" in out and "--replicates" in out and "--refuse-worse" in out
    assert all(name in out for name in preset_names())


def test_unknown_preset__is_refused_with_the_known_ones() -> None:
    with pytest.raises(SystemExit) as exc:
        main(["--preset", "no_such_preset", "--out", "unused"])
    assert exc.value.code == (
        f"study: unknown preset 'no_such_preset' (known: {', '.join(preset_names())})"
    )
