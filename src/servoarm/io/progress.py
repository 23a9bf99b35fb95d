"""A one-line progress bar on a terminal (stderr), redrawn at most ten times a second."""

from __future__ import annotations

import sys
import time


class ProgressBar:
    """Shows `done / total` of `unit` with a bar. Drawn only if `enabled` and the stream is a
    terminal (or `always` is set), so that logs and pipes get no carriage returns."""

    WIDTH = 30

    def __init__(
        self, total: float, label: str, unit: str = "", enabled: bool = True, stream=None, always: bool = False
    ):
        self.total, self.label, self.unit = max(float(total), 1e-12), label, unit
        self.stream = stream or sys.stderr
        self.enabled = enabled and (always or self.stream.isatty())
        self._last_draw = 0.0
        self._start = time.monotonic()
        self.extra = ""

    def update(self, done: float, extra: str = "") -> None:
        if not self.enabled:
            return
        self.extra = extra
        now = time.monotonic()
        if now - self._last_draw >= 0.1 or done >= self.total:
            self._last_draw = now
            self._draw(done, now)

    def _draw(self, done: float, now: float) -> None:
        fraction = min(max(done / self.total, 0.0), 1.0)
        filled = int(round(fraction * self.WIDTH))
        bar = "#" * filled + "-" * (self.WIDTH - filled)
        amount = f"{done:.4g}/{self.total:.4g} {self.unit}".rstrip()
        self.stream.write(f"\r{self.label} [{bar}] {fraction:4.0%} {amount} {now - self._start:.1f} s {self.extra}")
        self.stream.flush()

    def close(self) -> None:
        if self.enabled:
            self.stream.write("\n")
            self.stream.flush()
