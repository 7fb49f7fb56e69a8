"""Every test under tests/ros keeps DDS on this machine: discovery on loopback only and a
domain of this test process's own (tests/ros/test_live_dds.py sets one per test on top), even
a test that only builds messages or refuses a missing extra, so that none can reach the
network if rclpy starts a node."""

from __future__ import annotations

import os

import pytest


@pytest.fixture(autouse=True)
def _loopback_dds(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    monkeypatch.setenv("ROS_DOMAIN_ID", str(1 + os.getpid() % 101))
