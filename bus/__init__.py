"""Virtual time, buses and endpoints: the emulator's transport layer (stdlib, pyserial and mypy_extensions only)."""

import softloop_native

softloop_native.guard()   # before any module of the package loads: compiled or source
