"""``asv_common.config_io``: a mapping missing required fields is refused naming each of them
(and the file, when loaded from one), not with the constructor's count of positional
arguments."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import pytest

from asv_common.config_io import ConfigError, from_mapping, load_yaml


@dataclass(frozen=True)
class Inner:
    lx: float
    name: str = "x"


@dataclass(frozen=True)
class Outer:
    name: str
    radius: float
    inner: tuple[Inner, ...]
    mass: float = 1.0
    tags: tuple[str, ...] = field(default_factory=tuple)


def test_from_mapping__missing_fields__named_and_defaults_not_required():
    with pytest.raises(ConfigError) as exc:
        from_mapping(Outer, {"mass": 2.0})
    message = str(exc.value)
    assert message == "Outer: missing required field(s) ['name', 'radius', 'inner']", message
    assert "positional" not in message


def test_from_mapping__missing_field_of_a_nested_entry__named_with_its_place():
    with pytest.raises(ConfigError) as exc:
        from_mapping(Outer, {"name": "a", "radius": 1.0, "inner": [{"lx": 1.0}, {}]})
    assert str(exc.value) == "inner[1]: missing required field(s) ['lx']"


def test_load_yaml__missing_fields__prefixed_with_the_file(tmp_path: Path):
    path = tmp_path / "outer.yaml"
    path.write_text("radius: 2.0\n")
    with pytest.raises(ConfigError) as exc:
        load_yaml(Outer, path)
    assert str(exc.value) == f"{path}: Outer: missing required field(s) ['name', 'inner']"
