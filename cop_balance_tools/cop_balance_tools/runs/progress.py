"""The progress bar of the long commands (study, compare, replay-check), on stderr: on a
terminal one line rewritten at most 4 times a second; into a file or a pipe a line at every
further tenth done (so a log does not fill with bar updates)."""

import sys
import time


class Progress:

    def __init__(self, total: int, unit: str = 'runs', stream=None) -> None:
        self.total, self.unit, self.done, self.errors = max(int(total), 1), unit, 0, 0
        self.stream = stream if stream is not None else sys.stderr
        self.tty = bool(getattr(self.stream, 'isatty', lambda: False)())
        self.t0 = time.monotonic()
        self.last = float('-inf')          # the first update draws
        self._tenth = 0
        self._line = ''

    def print(self, text: str) -> None:
        """Print ``text`` on stdout above the bar (a terminal's bar line is cleared first and
        drawn again after)."""
        if self.tty and self._line:
            self.stream.write('\r\033[K')
            self.stream.flush()
        print(text, flush=True)
        if self.tty and self._line and self.done < self.total:
            self.stream.write(self._line)
            self.stream.flush()

    def update(self, row: dict = None, n: int = 1) -> None:
        """``n`` more done (``row``: a study row, whose ``error`` counts as an error)."""
        self.done = min(self.done + n, self.total)
        self.errors += bool(row and row.get('error'))
        now = time.monotonic()
        finished = self.done >= self.total
        if self.tty:
            if now - self.last < 0.25 and not finished:
                return
        else:
            tenth = int(10 * self.done / self.total)
            if tenth <= self._tenth and not finished:
                return
            self._tenth = tenth
        self.last = now
        frac = self.done / self.total
        eta = (now - self.t0) / frac * (1 - frac) if frac else 0.0
        bar = '#' * int(30 * frac) + '.' * (30 - int(30 * frac))
        errors = f', {self.errors} errors' if self.unit == 'runs' else ''
        line = (f'[{bar}] {self.done}/{self.total} {self.unit}{errors}, {now - self.t0:.0f} s, '
                f'eta {eta:.0f} s')
        self._line = line
        if self.tty:
            self.stream.write('\r' + line + ('\n' if finished else ''))
        else:
            self.stream.write(line + '\n')
        self.stream.flush()
