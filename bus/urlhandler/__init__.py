"""pyserial URL handlers of softloop: `softloop://RIG` runs a rig in the caller's process.

Importing this package registers nothing. pyserial finds the handler once its package is on
pyserial's search list, which host code can do by name, without importing anything of softloop:

    import serial
    serial.protocol_handler_packages.append("bus.urlhandler")
    port = serial.serial_for_url("softloop://regulator-bench?seed=3", timeout=1.0)

`register()` does the same (once). See `protocol_softloop` for the URL format.
"""

from __future__ import annotations

PACKAGE = __name__


def register() -> None:
    """Put this package on pyserial's handler search list (idempotent)."""
    import serial

    if PACKAGE not in serial.protocol_handler_packages:
        serial.protocol_handler_packages.append(PACKAGE)


def unregister() -> None:
    """Take it off again (for tests)."""
    import serial

    while PACKAGE in serial.protocol_handler_packages:
        serial.protocol_handler_packages.remove(PACKAGE)
