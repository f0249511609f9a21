"""Reaches into the Dynamixel SDK's port handler (the table of every reach: :mod:`lerobot_dextac.lerobot_compat`)."""

from __future__ import annotations

import logging

logger = logging.getLogger(__name__)


def set_port_baudrate(bus, baudrate: int) -> None:
    """The rate the SDK opens the port at (and LeRobot's handshake pings at)."""
    bus.port_handler.baudrate = int(baudrate)


def release_port_lock(bus) -> None:
    """A transfer that raised can leave the SDK's port lock set; every later transfer would be refused."""
    bus.port_handler.is_using = False
