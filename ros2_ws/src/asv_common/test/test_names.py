"""asv_common.names: every interface name is an asv_msgs type, every topic a relative name."""

from __future__ import annotations

import importlib
import re

from asv_common import names

INTERFACES = [n for n in names.__all__ if n.endswith("_TYPE")]
TOPICS = [n for n in names.__all__ if not n.endswith("_TYPE")]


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
