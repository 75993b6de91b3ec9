"""asv_common.names: every interface name is an asv_msgs type, every topic a relative name."""

from __future__ import annotations

import importlib
import re

from asv_common import names

STANDARD = {
    "ODOMETRY",
    "TRAVELLED_PATH",
    "REFERENCE_PATH",
    "SCENARIO_MARKERS",
    "THRUSTER_MARKERS",
    "MPC_HORIZON",
    "MPC_MARKERS",
    "DIAGNOSTICS",
    "ODOMETRY_TYPE",
    "PATH_TYPE",
    "MARKER_ARRAY_TYPE",
    "DIAGNOSTIC_ARRAY_TYPE",
    "TF",
    "TF_STATIC",
    "TF_MESSAGE_TYPE",
    "STANDARD_TOPICS",
    "LATCHED_STANDARD_TOPICS",
}
INTERFACES = [n for n in names.__all__ if n.endswith("_TYPE") and n not in STANDARD]
TOPICS = [n for n in names.__all__ if not n.endswith("_TYPE") and n not in STANDARD]


def test_interface_names__are_the_generated_types():
    for constant in INTERFACES:
        package, kind, name = getattr(names, constant).split("/")
        cls = getattr(importlib.import_module(f"{package}.{kind}"), name)
        assert f"{cls.__module__.split('.')[0]}/{kind}/{cls.__name__}" == getattr(names, constant)


def test_topic_names__relative_and_one_per_constant():
    values = [getattr(names, constant) for constant in TOPICS]
    assert all(v and not v.startswith("/") and "/" not in v for v in values)
    assert len(set(values)) == len(values)


def test_topic_of_each_interface__its_type_name_in_snake_case():
    for constant in INTERFACES:
        type_name = getattr(names, constant).rsplit("/", 1)[1]
        snake = re.sub(r"(?<!^)(?=[A-Z])", "_", type_name).lower()
        assert getattr(names, constant.removesuffix("_TYPE")) == snake


def test_standard_topics__relative_except_diagnostics__types_exist__latched_ones_listed():
    every = {getattr(names, c) for c in STANDARD if not c.endswith(("_TYPE", "TOPICS"))}
    assert set(names.STANDARD_TOPICS) | {names.DIAGNOSTICS} == every
    assert all(not t.startswith("/") for t in names.STANDARD_TOPICS)
    assert names.DIAGNOSTICS == "/diagnostics"  # what aggregators and rqt expect
    assert set(names.LATCHED_STANDARD_TOPICS) <= set(names.STANDARD_TOPICS)
    for type_name in {*names.STANDARD_TOPICS.values(), names.DIAGNOSTIC_ARRAY_TYPE}:
        package, kind, name = type_name.split("/")
        assert hasattr(importlib.import_module(f"{package}.{kind}"), name), type_name
    custom = {getattr(names, c) for c in TOPICS}
    assert not custom & set(names.STANDARD_TOPICS)
