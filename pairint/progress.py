"""Progress of the steps that take more than a few seconds (scene generation, feature and appearance
extraction): a tqdm bar on a terminal; in CI (``CI=true``) or when stderr is not a terminal, one line at
most every ``interval_s`` seconds (count, percent, elapsed, ETA) and a last line, so no step is silent for
long and logs stay short. Steps that finish within ``quiet_s`` print nothing in that mode."""

from __future__ import annotations

import os
import sys
import threading
import time
from pathlib import Path


def interactive() -> bool:
    """A person at a terminal (stderr is a TTY and not CI)."""
    return os.environ.get("CI", "").lower() not in ("1", "true", "yes") and sys.stderr.isatty()


def plural(unit: str) -> str:
    if unit.endswith("och"):  # epoch -> epochs (a hard "ch"), batch -> batches
        return unit + "s"
    return unit + ("es" if unit.endswith(("s", "x", "ch", "sh")) else "s")


def plural_count(n: int, unit: str) -> str:
    """``1 epoch``, ``3 epochs``."""
    return f"{n} {unit if n == 1 else plural(unit)}"


class Progress:
    """``with Progress("stage1 features", total=7, unit="scene") as p: ... p.update()``.

    ``lines=True, interval_s=0``: one line per item whatever the terminal (folds, ablation runs).
    ``keepalive``: for steps whose single items can take longer than ``interval_s`` (a demo scene, a
    cross-validation fold), a thread repeats the line every ``interval_s`` while no item finishes."""

    def __init__(self, desc: str, total: int | None, unit: str = "item", interval_s: float = 5.0,
                 quiet_s: float = 2.0, enabled: bool = True, stream=None, done_line: bool = True,
                 keepalive: bool = False, lines: bool = False) -> None:
        self.desc, self.total, self.unit = desc, total, unit
        self.done_line = done_line  # False: the caller prints its own summary line when the step ends
        self.note = ""  # appended to each line (a running loss, the best so far)
        self.interval_s, self.quiet_s = float(interval_s), float(quiet_s)
        self.enabled = enabled
        self.stream = stream
        self.n = 0
        self._t0 = self._last = time.perf_counter()
        self._printed = False
        self._bar = None
        # lines: coarse steps (a fold, a run of minutes) keep one line each, on a terminal too, between the
        # epoch lines they contain
        if enabled and stream is None and not lines and interactive():
            from tqdm import tqdm  # noqa: PLC0415

            self._bar = tqdm(total=total, desc=desc, unit=unit, leave=False)
        self._lock = threading.Lock()
        self._stop = threading.Event()
        if enabled and keepalive and self._bar is None:
            threading.Thread(target=self._keep_alive, daemon=True, name=f"progress {desc}").start()

    def _keep_alive(self) -> None:
        while not self._stop.wait(min(1.0, self.interval_s)):
            with self._lock:
                now = time.perf_counter()
                if now - self._last >= self.interval_s and not self._stop.is_set():
                    self._emit(self.line())
                    self._last = now

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc) -> None:
        self.close(failed=exc[0] is not None)

    def line(self) -> str:
        elapsed = time.perf_counter() - self._t0
        if self.total is None and self.n == 0:  # a wait with nothing to count (imports): the time alone
            return f"[{self.desc}] {elapsed:.1f} s" + (f", {self.note}" if self.note else "")
        text = f"[{self.desc}] {self.n}"
        if self.total:
            text += f"/{self.total} {plural(self.unit)} ({100 * self.n / self.total:.0f}%)"
            if 0 < self.n < self.total:
                text += f", ETA {elapsed / self.n * (self.total - self.n):.0f} s"
        else:
            text += f" {plural(self.unit)}"
        text = f"{text}, {elapsed:.1f} s"
        return f"{text}, {self.note}" if self.note else text

    def update(self, n: int = 1, note: str | None = None) -> None:
        """``note``: replaces the text shown after the counts (kept for the next lines)."""
        self.n += n
        if note is not None:
            self.note = note
            if self._bar is not None:
                self._bar.set_postfix_str(note, refresh=False)
        if not self.enabled:
            return
        if self._bar is not None:
            self._bar.update(n)
            return
        with self._lock:
            now = time.perf_counter()
            if now - self._last >= self.interval_s or (not self._printed and now - self._t0 >= self.quiet_s):
                self._emit(self.line())
                self._last = now

    def _emit(self, text: str) -> None:
        print(text, file=self.stream or sys.stderr, flush=True)
        self._printed = True

    def close(self, failed: bool = False) -> None:
        self._stop.set()
        if self._bar is not None:
            self._bar.close()
            self._bar = None
            return
        with self._lock:
            if self.enabled and self.done_line and not failed and (self._printed or time.perf_counter() - self._t0 >= self.quiet_s):
                self._emit(self.line() + " done")


def status(text: str, stream=None) -> None:
    """One line on stderr before a step that is slow to start (imports, a database opened), so the wait is
    never silent."""
    print(text, file=stream or sys.stderr, flush=True)


def pairint_command() -> str:
    """How to run pairint again from this shell, for the commands a run prints: ``pairint`` when that name on
    PATH is the executable running now, else that executable's path (``.venv/bin/pairint`` after `make setup`
    without an activated venv, as the README runs it)."""
    import shutil  # noqa: PLC0415

    argv0 = Path(sys.argv[0])
    running = argv0 if argv0.name == "pairint" else Path(sys.executable).with_name("pairint")
    if not running.is_file():
        return "pairint"
    on_path = shutil.which("pairint")
    if on_path and Path(on_path).resolve() == running.resolve():
        return "pairint"
    here = Path.cwd().resolve()
    full = running.absolute()
    return str(full.relative_to(here)) if full.is_relative_to(here) else str(full)
