"""What a person (or a scheduler) watching a training sees: one compact line per epoch, and honest exit codes
when the run is stopped by SIGINT / SIGTERM (last.ckpt written, the MLflow run marked KILLED, exit 130 / 143).

Wiring (kept to one line each in ``pairint.training.trainer``): ``progress_callbacks(...)`` joins the Trainer's
callbacks, ``killed_on_stop(logger)`` wraps ``trainer.fit``; the CLI wraps a command in
``stop_signals()``.
"""

from __future__ import annotations

import contextlib
import os
import random
import signal
import sys
import time
from pathlib import Path

import lightning as L
import numpy as np
import torch
from lightning.pytorch.callbacks import Callback

from pairint.io import atomic_write
from pairint.progress import Progress

# signals received by the handlers of stop_signals(), newest last
_received: list[int] = []


class Interrupted(KeyboardInterrupt):
    """A run stopped by a signal; ``exit_code`` is the shell's 128 + signal number (SIGINT 130, SIGTERM 143)."""

    def __init__(self, signum: int) -> None:
        super().__init__(f"stopped by {signal.Signals(signum).name}")
        self.signum = int(signum)
        self.exit_code = 128 + int(signum)


def received_signal() -> int | None:
    return _received[-1] if _received else None


def _raise_interrupt(signum, _frame) -> None:
    _received.append(int(signum))
    raise KeyboardInterrupt(signal.Signals(signum).name)


@contextlib.contextmanager
def stop_signals():
    """SIGINT and SIGTERM raise KeyboardInterrupt in the main thread (so ``finally`` blocks, Lightning's own
    interrupt handling and MLflow status updates run), and leave the block as :class:`Interrupted` carrying
    the exit code. Lightning chains its SIGTERM handler in front of this one during ``fit``."""
    _received.clear()
    previous = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    for s in previous:
        signal.signal(s, _raise_interrupt)
    try:
        yield
    except (KeyboardInterrupt, SystemExit) as exc:
        if isinstance(exc, Interrupted):
            raise
        signum = received_signal()
        if signum is None and isinstance(exc, KeyboardInterrupt):
            signum = int(signal.SIGINT)
        if signum is None:
            raise
        raise Interrupted(signum) from exc
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


@contextlib.contextmanager
def killed_on_stop(logger):
    """Around ``trainer.fit``: when a stop signal ends it (Lightning turns it into ``sys.exit``), mark the
    MLflow run KILLED (Lightning has just marked it FAILED) and raise :class:`Interrupted`."""
    try:
        yield
    except (KeyboardInterrupt, SystemExit) as exc:
        signum = exc.signum if isinstance(exc, Interrupted) else received_signal()
        if signum is None and isinstance(exc, KeyboardInterrupt):
            signum = int(signal.SIGINT)
        if signum is None:
            raise
        if logger is not None and getattr(logger, "run_id", None):
            with contextlib.suppress(Exception):  # tracking trouble must not hide the interruption
                logger.experiment.set_terminated(logger.run_id, "KILLED")
        raise Interrupted(signum) from exc


def quiet_terminal() -> bool:
    """CI (CI=true) or output not to a terminal: no progress bars, one line per step that matters."""
    return os.environ.get("CI", "").lower() in ("1", "true", "yes") or not sys.stderr.isatty()


class EpochLine(Callback):
    """After each epoch, one line on stderr: epoch n/N, train and val losses, the monitored val metric, the best
    so far (and its epoch), and the epoch's seconds. Within an epoch, a heartbeat through
    :class:`pairint.progress.Progress` (a bar on a terminal; in CI or a log, a line at most every
    ``interval_s``: batch i/n, running loss, ETA), so a long epoch is never silent."""

    def __init__(self, name: str, monitor: str, mode: str = "max", stream=None, interval_s: float = 5.0,
                 quiet_s: float = 2.0) -> None:
        self.name, self.monitor, self.mode = name, monitor, mode
        self.stream = stream
        self.interval_s, self.quiet_s = interval_s, quiet_s
        self.best: float | None = None
        self.best_epoch: int | None = None
        self._t0 = time.perf_counter()
        self._batches: Progress | None = None
        self._note_t = -float("inf")  # when the running loss was last read

    def on_train_epoch_start(self, trainer: L.Trainer, pl_module) -> None:
        self._t0 = time.perf_counter()
        self._note_t = -float("inf")  # the first batch's loss is shown
        if trainer.is_global_zero:
            total = trainer.num_training_batches
            self._batches = Progress(f"{self.name} epoch {trainer.current_epoch + 1}/{trainer.max_epochs}",
                                     total=int(total) if total and total != float("inf") else None, unit="batch",
                                     interval_s=self.interval_s, quiet_s=self.quiet_s, stream=self.stream,
                                     done_line=False)

    def on_train_batch_end(self, trainer: L.Trainer, pl_module, outputs, batch, batch_idx: int) -> None:
        if self._batches is None:
            return
        note = None
        now = time.perf_counter()
        if now - self._note_t >= 1.0:  # float(loss) waits for the device: at most once a second, not every step
            loss = outputs.get("loss") if isinstance(outputs, dict) else outputs
            note = f"loss {float(loss):.4f}" if loss is not None else None
            self._note_t = now
        self._batches.update(1, note=note)

    def _close_batches(self) -> None:
        if self._batches is not None:
            self._batches.close()
            self._batches = None

    def on_exception(self, trainer: L.Trainer, pl_module, exception: BaseException) -> None:
        self._close_batches()

    def on_train_epoch_end(self, trainer: L.Trainer, pl_module) -> None:
        self._close_batches()
        if not trainer.is_global_zero:
            return
        m = {k: float(v) for k, v in trainer.callback_metrics.items() if getattr(v, "numel", lambda: 1)() == 1}
        epoch = trainer.current_epoch
        value = m.get(self.monitor)
        if value is not None and (self.best is None or (value > self.best if self.mode == "max" else value < self.best)):
            self.best, self.best_epoch = value, epoch
        parts = [f"[{self.name}] epoch {epoch + 1}/{trainer.max_epochs}"]
        for key in ("train/loss", "val/loss", self.monitor):
            if key in m:
                parts.append(f"{key} {m[key]:.4f}")
        if self.best is not None:
            parts.append(f"best {self.monitor} {self.best:.4f} (epoch {self.best_epoch + 1})")
        parts.append(f"{time.perf_counter() - self._t0:.1f} s")
        print("  ".join(parts), file=self.stream or sys.stderr, flush=True)


class LastOnInterrupt(Callback):
    """On Ctrl-C / SIGTERM, write out/checkpoints/last.ckpt of the model as it is (a mid-epoch state when
    stopped inside an epoch; ``resume=true`` continues from it)."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)

    def on_exception(self, trainer: L.Trainer, pl_module, exception: BaseException) -> None:
        if not isinstance(exception, (KeyboardInterrupt, SystemExit)) or not trainer.is_global_zero:
            return
        with contextlib.suppress(Exception):  # atomic_write: a temporary name a later run's clean-up knows
            atomic_write(self.path, trainer.save_checkpoint)


class RandomState(Callback):
    """The global random generators (torch, NumPy, Python) saved with every checkpoint and put back on resume:
    the dropout masks and the training-step draws (Stage 2's flips) of a resumed epoch are then those of an
    uninterrupted run. With the epoch-aware samplers (pairint.training.datamodules), a run resumed from an
    epoch's checkpoint trains the same weights as one that went straight on (not mid-epoch, not under DDP)."""

    def state_dict(self) -> dict:
        # tensors and plain values only: checkpoints are read with weights_only=True (pairint.models.checkpoints)
        name, keys, pos, has_gauss, cached = np.random.get_state()
        return {"torch": torch.get_rng_state(), "numpy_keys": torch.as_tensor(keys.astype(np.int64)),
                "numpy": [str(name), int(pos), int(has_gauss), float(cached)], "python": random.getstate()}

    def load_state_dict(self, state_dict: dict) -> None:
        torch.set_rng_state(state_dict["torch"])
        name, pos, has_gauss, cached = state_dict["numpy"]
        np.random.set_state((name, state_dict["numpy_keys"].numpy().astype(np.uint32), pos, has_gauss, cached))
        random.setstate(state_dict["python"])


def progress_callbacks(name: str, monitor: str, out: Path, mode: str = "max") -> list[Callback]:
    """The callbacks every pairint Trainer gets: the per-epoch line, last.ckpt on interruption, and the random
    state saved with each checkpoint."""
    return [EpochLine(name, monitor, mode), LastOnInterrupt(Path(out) / "checkpoints" / "last.ckpt"), RandomState()]
