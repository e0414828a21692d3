"""The recorder: a listener that streams the server's record rows to a CSV file.

Rows reach it from the housekeeping side every 50 ms and are appended at once (buffered);
once a second the file is ``fsync``ed, so a killed server leaves a readable file up to its last
second, and memory stays bounded however long the run. The format is
:mod:`rthshil.record`'s, the same as ``rthshil virtual --record``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..record import RecordWriter
from .listener import Listener


class Recorder(Listener):
    def __init__(self, path: str | Path):
        self.writer = RecordWriter(path)
        self.path = self.writer.path

    def on_rows(self, rows: np.ndarray) -> None:
        self.writer.write(rows)

    def on_second(self, status: dict) -> None:
        self.writer.sync()

    def stop(self) -> None:
        self.writer.close()
