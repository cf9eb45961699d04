"""Progress of a run on stderr: simulated time, steps per second and ETA (tqdm). Silent when
stderr is not a terminal or when asked to be quiet."""
from __future__ import annotations

import sys
import time


def next_chunk(steps: int, spent_s: float, chunk: int) -> int:
    """Steps to run before the next progress update and guard check, from the last chunk's `steps`
    and the `spent_s` they took: about 0.2 s of work (the trajectory does not depend on it)."""
    return max(1, min(100000, int(steps * 0.2 / spent_s) if spent_s > 0 else chunk * 2))


class Progress:
    def __init__(self, t0: float, t_end: float, step0: int, quiet: bool = False, desc: str = "run",
                 label: str = "t", unit: str = "s", service_per_s: float | None = None):
        """Counts `label` from t0 to t_end in `unit`: simulated seconds, or service hours. With
        service_per_s (a direct run's wear acceleration a), the bar also shows the service worn,
        a x t, in hours."""
        self.enabled = not quiet and sys.stderr.isatty()
        self.service_per_s = service_per_s
        self.step0 = step0
        self.wall0 = time.perf_counter()
        self.bar = None
        if self.enabled:
            import os

            from tqdm import tqdm
            # A terminal that reports no size (some ptys, CI consoles) would get no bar at all from
            # tqdm's dynamic width: it gets a fixed one. The terminal's own size, not $COLUMNS
            # (shutil's first choice), is what tqdm reads.
            try:
                size = os.get_terminal_size(sys.stderr.fileno())
            except OSError:
                size = os.terminal_size((0, 0))
            sized = size.columns > 0 and size.lines > 0
            self.bar = tqdm(total=t_end, initial=t0, desc=desc, unit="s", unit_scale=False,
                            bar_format="{desc}: {percentage:3.0f}%|{bar}| " + label + " = {n:.4g}/{total:.4g} " + unit +
                                       " [{elapsed}<{remaining}{postfix}]",
                            file=sys.stderr, dynamic_ncols=sized, ncols=None if sized else 100, nrows=None if sized else 20,
                            smoothing=0.1)

    def steps_per_s(self, step: int) -> float:
        dt = time.perf_counter() - self.wall0
        return (step - self.step0) / dt if dt > 0 else 0.0

    def update(self, t: float, step: int):
        if self.bar is not None:
            self.bar.update(min(t, self.bar.total) - self.bar.n)   # t may pass the end by rounding
            post = f"{self.steps_per_s(step):,.0f} steps/s"
            if self.service_per_s is not None:
                post = f"service {self.service_text(t)}, " + post
            self.bar.set_postfix_str(post, refresh=False)

    def service_text(self, t: float) -> str:
        """The service a direct run has worn by simulated time t: a x t, in hours."""
        return f"{self.service_per_s * t / 3600.0:,.4g} h"

    def close(self):
        if self.bar is not None:
            self.bar.close()
