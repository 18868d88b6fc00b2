"""Progress of a long job on stderr, in the form its output takes.

On a terminal: a tqdm bar, redrawn in place. Otherwise (a log file, a pipe, CI): one plain
line every ``every_s`` of wall time and one at the end, with what is done, the rate and the
ETA, so that ``2> run.log`` keeps a few lines instead of every redraw. Nothing when disabled.
"""

import sys
import time


class ProgressReport:
    """Progress towards ``total`` (in ``unit``: 'sim s' or 'runs'), labelled ``label``."""

    def __init__(self, label: str, total: float, enabled: bool, unit: str = 'sim s',
                 stream=None, every_s: float = 10.0):
        self.label, self.total, self.unit = label, float(total), unit
        self.enabled = enabled
        self.stream = stream if stream is not None else sys.stderr
        self.every_s = every_s
        self.done = 0.0
        self.start = time.monotonic()
        self._last_line = self.start
        self._postfix = ''
        self.bar = None
        if enabled and _is_terminal(self.stream):
            import tqdm
            tqdm.tqdm.monitor_interval = 0
            if unit == 'sim s':
                self.bar = tqdm.tqdm(
                    total=round(self.total, 6), file=self.stream, dynamic_ncols=True,
                    bar_format='{l_bar}{bar}| {n:.2f}/{total:.1f} sim s [{elapsed}<{remaining}'
                               '{postfix}]')
            else:
                self.bar = tqdm.tqdm(total=int(self.total), file=self.stream, unit=unit,
                                     desc=label, dynamic_ncols=True, smoothing=0.1)

    def update(self, done: float, postfix: str = '') -> None:
        """``done`` so far (absolute), and a short text (e.g. 'RTF 0.52', '3 diverged')."""
        if not self.enabled:
            return
        step, self.done, self._postfix = done - self.done, done, postfix
        if self.bar is not None:
            if postfix:
                self.bar.set_postfix_str(postfix, refresh=False)
            self.bar.update(step)
            return
        now = time.monotonic()
        if now - self._last_line >= self.every_s:
            self._last_line = now
            self._line(now)

    def close(self) -> None:
        """Close the bar, or write the last line (when anything was done since the last)."""
        if self.bar is not None:
            self.bar.close()
        elif self.enabled and self.done > 0:
            self._line(time.monotonic())

    def _line(self, now: float) -> None:
        elapsed = now - self.start
        rate = self.done / elapsed if elapsed > 0 else 0.0
        eta = (self.total - self.done) / rate if rate > 0 else float('nan')
        done = f'{self.done:.1f}/{self.total:.1f}' if self.unit == 'sim s' else \
            f'{self.done:.0f}/{self.total:.0f}'
        extra = f', {self._postfix}' if self._postfix else ''
        self.stream.write(f'{self.label}: {done} {self.unit}{extra}, {elapsed:.0f} s elapsed, '
                          f'ETA {eta:.0f} s\n')
        self.stream.flush()


def _is_terminal(stream) -> bool:
    try:
        return stream.isatty()
    except (AttributeError, ValueError):
        return False
