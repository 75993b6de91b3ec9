"""asv_common.gc_freeze: a node process freezes after configure; other processes never do."""

from __future__ import annotations

import gc

import pytest

from asv_common import gc_freeze


@pytest.fixture(autouse=True)
def _restore():
    yield
    gc_freeze._enabled = False
    gc.unfreeze()


def test_after_configure__only_once_enabled_and_not_with_asv_gc_freeze_0(monkeypatch):
    gc.unfreeze()
    assert not gc_freeze.after_configure() and gc.get_freeze_count() == 0  # a test process
    monkeypatch.setenv(gc_freeze.GC_FREEZE_ENV, "0")
    gc_freeze.enable_for_this_process()
    assert not gc_freeze.after_configure() and gc.get_freeze_count() == 0
    monkeypatch.delenv(gc_freeze.GC_FREEZE_ENV)
    gc_freeze.enable_for_this_process()
    kept = [[] for _ in range(10)]  # tracked and alive at configure: frozen
    assert gc_freeze.after_configure() and gc.get_freeze_count() >= len(kept)
