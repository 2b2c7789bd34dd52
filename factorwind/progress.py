"""A progress bar over a run's named steps, shown from the first second with the time left.

A verb whose first seconds go to imports, reading and compiling (before any
per-iteration bar of its own) creates a :class:`StepBar` first thing: each step
has a rough weight in seconds, the bar moves with the clock inside a step and
jumps to the step's end when the next one starts, and the time left is the
weights still to come, scaled by how fast the finished steps went here.
"""

from __future__ import annotations

import threading
import time


class StepBar:
    """A progress bar over named steps, moving with the time each step is expected to take.

    The bar exists from the first second; within a step it advances with the clock up to
    95 % of the step's weight, so tqdm's rate (weight per second) gives an ETA throughout.
    ``enabled`` False: no bar, ``log`` lines only; ``file``: where the bar goes (default stderr);
    ``name``: the verb, first on the bar.  Create it before the slow imports: it needs only tqdm.
    """

    def __init__(self, steps: dict[str, float], enabled: bool, log=print, file=None, name: str = "demo"):
        self.steps, self.log, self.bar, self.name = steps, log, None, name
        self._done, self._current, self._started = 0.0, None, time.monotonic()
        self._t0 = self._started
        self._lock, self._stop = threading.Lock(), threading.Event()
        if enabled:
            import shutil

            from tqdm import tqdm

            # a terminal that reports no size (some ptys) would get an empty bar: 80 columns then
            self.bar = tqdm(total=sum(steps.values()), desc=name, leave=False, mininterval=0.2, file=file,
                            ncols=shutil.get_terminal_size().columns, nrows=shutil.get_terminal_size().lines,
                            bar_format="{desc}|{bar}| {elapsed} elapsed")
            self._thread = threading.Thread(target=self._tick, daemon=True)
            self._thread.start()

    def step(self, name: str, message: str | None = None) -> None:
        """Start step ``name`` (a key of ``steps``), finishing the one before."""
        with self._lock:
            if self._current is not None:
                self._done += self.steps[self._current]
            self._current, self._started = name, time.monotonic()
            if self.bar is not None:
                self._move()
        if message:
            self.say(message)

    def say(self, message: str) -> None:
        """A log line that does not break the bar."""
        if self.bar is not None:
            self.bar.write(message, file=self.bar.fp)
        else:
            self.log(message)

    def close(self) -> None:
        """Remove the bar (again: a no-op)."""
        self._stop.set()
        if self.bar is not None:
            self._thread.join()
            self.bar.close()
            self.bar = None

    def _move(self) -> None:
        names, total = list(self.steps), sum(self.steps.values())
        weight = self.steps.get(self._current, 0.0)
        n = self._done + min(time.monotonic() - self._started, 0.95 * weight)
        elapsed = time.monotonic() - self._t0
        # the weights' seconds, scaled by how fast the finished steps went on this machine
        in_step = time.monotonic() - self._started
        pace = elapsed / n if self._done > 0 and n > 0 else 1.0
        if weight > 0:  # a step running over its weight slows the whole estimate down with it
            pace = max(pace, in_step / weight)
        eta = max(0.0, (total - n) * pace)
        step = f"step {names.index(self._current) + 1}/{len(names)} {self._current}" if self._current else ""
        self.bar.n = n
        left = f"~{int(eta) // 60}:{int(eta) % 60:02d} left"
        self.bar.set_description_str(f"{self.name} {100 * n / total:3.0f}% {step}, {left} ", refresh=False)
        self.bar.refresh()

    def _tick(self) -> None:
        while not self._stop.wait(0.5):
            with self._lock:
                self._move()
