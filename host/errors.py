"""Errors the host code raises for things a user can cause.

Every class here carries a one-line message meant for a person at a terminal; the CLI prints it as
``softloop: error: <message>`` and exits with :attr:`HostError.exit_code` (1: the device or the
port). Errors in the *values* a user typed (an address, a set point out of the sensor's range) are
plain :class:`ValueError` and exit with 2, like argparse's usage errors.
"""

from __future__ import annotations


class HostError(Exception):
    """Base of every device- or port-side failure; ``str(exc)`` is one line."""

    exit_code = 1


class PortError(HostError):
    """The serial port cannot be opened, is busy, or vanished while in use."""


class FirmataError(HostError):
    """The board answered, but not in a way the Firmata client can use."""


class FirmataTimeout(FirmataError):
    """No (matching) Firmata answer arrived within the timeout."""


class MalformedReply(FirmataError):
    """The board sent a frame that is not a well-formed Firmata message of the expected kind."""


class NoDevice(HostError):
    """Nothing acknowledges at an I2C address (StandardFirmata reports it as a short read)."""


class ExperimentError(HostError):
    """A bench protocol could not proceed (e.g. the actuator never vented to atmosphere)."""


class OutputError(HostError):
    """A result file opened before the run could not be written to the end (a full disk, a network
    share gone): the message names the file and says it is incomplete."""
