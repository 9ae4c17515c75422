"""Transaction traces: JSON lines with virtual timestamps.

Every record is a flat dict with at least `t_ns` (virtual nanoseconds) and `kind` (`i2c`, `uart`,
…). Records are written with sorted keys and no whitespace variation, so two runs of one rig with
one seed and the same host bytes give byte-identical files.
"""

from __future__ import annotations

import json
from typing import IO


class JsonlTrace:
    """A callable sink: `trace(record)` appends one line."""

    def __init__(self, stream: IO[str]):
        self.stream = stream
        self.records = 0

    def __call__(self, record: dict) -> None:
        self.stream.write(json.dumps(record, sort_keys=True, separators=(",", ":")) + "\n")
        self.records += 1

    def close(self) -> None:
        self.stream.flush()
