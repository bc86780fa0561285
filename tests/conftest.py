"""Shared pytest configuration.

With ``COMMAWARE_NO_SKIP=1`` (set by ``make test`` and so by CI, where every extra is
installed) a skipped test fails instead: a skip there can only mean a missing install step,
and it must not hide a check.
"""

from __future__ import annotations

import os

import pytest


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    report = outcome.get_result()
    if os.environ.get("COMMAWARE_NO_SKIP") == "1" and report.skipped:
        report.outcome = "failed"
        report.longrepr = f"skipped under COMMAWARE_NO_SKIP=1: {report.longrepr}"


@pytest.hookimpl(hookwrapper=True)
def pytest_make_collect_report(collector):
    outcome = yield
    report = outcome.get_result()
    if os.environ.get("COMMAWARE_NO_SKIP") == "1" and report.skipped:
        report.outcome = "failed"
        report.longrepr = f"module skipped under COMMAWARE_NO_SKIP=1: {report.longrepr}"
