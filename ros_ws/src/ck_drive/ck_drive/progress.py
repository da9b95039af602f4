"""Progress bar of a run: simulated time and real-time factor, on stderr."""

from __future__ import annotations

import sys
import time

from tqdm import tqdm


def bar_disabled(shown: bool) -> bool | None:
    """tqdm's ``disable`` for a bar the user asked for (``shown``) or not: None draws it only when
    stderr is a terminal, so a log a run writes to a file holds no carriage-return redraws."""
    return None if shown else True


class Progress:
    """Shows ``sim t / T s`` and the real-time factor; silent when ``enabled`` is False."""

    def __init__(self, n_steps: int, period_s: float, label: str, enabled: bool = True) -> None:
        self._period_s = period_s
        self._shown = 0
        self._start = time.monotonic()
        self.first_step_at: float | None = None
        """Monotonic time (s) the first complete step was reported (None before)."""
        self._bar = tqdm(
            total=round(n_steps * period_s, 3), unit="s", desc=label, file=sys.stderr, disable=bar_disabled(enabled),
            bar_format="{desc}: {percentage:3.0f}%|{bar}| sim {n:.2f}/{total:.2f} s {postfix}",
            leave=False, mininterval=0.25,
        )

    def update(self, steps_done: int) -> None:
        """Advance the bar to ``steps_done`` steps (cheap: redraws at most four times a second)."""
        if steps_done and self.first_step_at is None:
            self.first_step_at = time.monotonic()
        if steps_done - self._shown < 50:
            return
        sim_s = steps_done * self._period_s
        self._bar.update(round(sim_s - self._shown * self._period_s, 6))
        self._shown = steps_done
        wall_s = time.monotonic() - self._start
        if wall_s > 0:
            self._bar.set_postfix_str(f"RTF {sim_s / wall_s:.2f}x", refresh=False)

    def close(self) -> None:
        """Remove the bar."""
        self._bar.close()
