"""The training loop's named parts (docs/training.md, docs/architecture.md).

`experiment.train` is a short `for` over these; each is small and tested on
its own (tests/test_loop.py):

  itstime       the one cadence test: is `step` a log / validation / save step
  prefetch      batches put on the device two steps ahead (overlapped dispatch)
  Progress      the progress line, metrics.jsonl and TensorBoard
  BestVal       validation and the best-val checkpoint (train.select = "val")
  Saver         the checkpoint cadence, finiteness before every save, the save on interrupt
  FiniteWatch   the non-finite policy without a host sync per step
  Timing        first-step time, steps/s, WORKDIR/train_time.json
  StopOnSignal  SIGINT / SIGTERM: finish the step, save, stop
"""
from __future__ import annotations

import collections
import json
import os
import time
from typing import Any, Callable, Iterator

import jax
import jax.numpy as jnp
import numpy as np
from absl import logging

from stylepred_jax import host, io_util
from stylepred_jax.errors import Interrupted, NonFiniteError


def itstime(step: int, every: int, end: int) -> bool:
  """True at every `every`-th step and at the run's last step (`every` <= 0: never)."""
  return every > 0 and (step % every == 0 or step == end)


def prefetch(batches: Iterator[Any], put: Callable[[Any], Any], size: int = 2) -> Iterator[Any]:
  """`put(batch)` (host -> device, asynchronous) for the next `size` batches ahead.

  The batches themselves are the same pure function of (seed, step) as
  without prefetching, so resume stays bit-identical.
  """
  queue: collections.deque = collections.deque()
  for b in batches:
    queue.append(put(b))
    if len(queue) > size:
      yield queue.popleft()
  while queue:
    yield queue.popleft()


def fmt_time(s: float) -> str:
  s = int(max(s, 0))
  return f"{s // 3600}h{s % 3600 // 60:02d}m{s % 60:02d}s" if s >= 3600 else f"{s // 60}m{s % 60:02d}s"


def finite_tree(tree) -> bool:
  return all(bool(np.isfinite(np.asarray(x)).all()) for x in jax.tree_util.tree_leaves(tree))


def _tb_tag(key: str) -> str:
  if key == "loss" or key.startswith("l_"):
    return f"loss/{key}"
  if key in ("p_teacher", "learning_rate"):
    return f"schedule/{key}"
  return f"val/{key}" if key.startswith("val_") else f"train/{key}"


class MetricsLog:
  """WORKDIR/metrics.jsonl: on resume at step s, records after s are dropped first.

  With `tensorboard` and tensorboardX installed, the same scalars also go to
  TensorBoard event files in WORKDIR (`tensorboard --logdir WORKDIR`); a resumed
  run purges the events past step s, as metrics.jsonl does.
  """

  def __init__(self, workdir: str, start: int, tensorboard: bool = False):
    self.path = os.path.join(workdir, "metrics.jsonl")
    kept = []
    if os.path.exists(self.path):
      with open(self.path, encoding="utf-8") as f:
        for line in f:
          try:
            rec = json.loads(line)
          except ValueError:
            continue                                    # a line torn by a kill
          if int(rec.get("step", 0)) <= start:
            kept.append(json.dumps(rec))
    io_util.atomic_write_text(self.path, "".join(k + "\n" for k in kept))
    self._f = open(self.path, "a", encoding="utf-8")
    self._tb = None
    if tensorboard:
      try:
        from tensorboardX import SummaryWriter
      except ImportError:
        logging.info("tensorboardX not installed (the viz extra): no TensorBoard events")
      else:
        self._tb = SummaryWriter(workdir, purge_step=start + 1 if start else None, flush_secs=30)

  def write(self, rec: dict) -> None:
    clean, _ = io_util.to_strict_json(rec)
    self._f.write(json.dumps(clean, allow_nan=False) + "\n")
    self._f.flush()
    if self._tb is not None:
      for k, v in clean.items():
        if k != "step" and isinstance(v, (int, float)) and not isinstance(v, bool):
          self._tb.add_scalar(_tb_tag(k), v, int(clean["step"]))

  def close(self) -> None:
    self._f.close()
    if self._tb is not None:
      self._tb.close()


class Timing:
  """Wall time of the run: the first (compiling) step, steps/s after it, train_time.json."""

  def __init__(self, start: int):
    self.t0, self.t1, self.start = time.time(), None, start

  def after_step(self, metrics: dict) -> None:
    if self.t1 is None:
      jax.block_until_ready(metrics["loss"])
      self.t1 = time.time()
      logging.info("first step done in %.1fs (compilation included)", self.t1 - self.t0)

  def rate(self, done: int) -> float:
    """Steps/s from the end of the first (compiling) step on, when there is one."""
    if self.t1 is not None and done > self.start + 1:
      return (done - self.start - 1) / max(time.time() - self.t1, 1e-9)
    return (done - self.start) / max(time.time() - self.t0, 1e-9)

  def record(self, workdir: str, steps: int) -> None:
    """WORKDIR/train_time.json: wall seconds and steps of training, summed over resumes;
    `machine`, this process's; `numerics`, every distinct `host.numerics()` the run's
    processes trained under, in order (one entry unless a resume ran elsewhere)."""
    path = os.path.join(workdir, "train_time.json")
    rec = {"seconds": 0.0, "steps": 0}
    if os.path.exists(path):
      try:
        rec = io_util.read_json(path)
      except ValueError:
        pass
    here, seen = host.numerics(), list(rec.get("numerics", []))
    if here not in seen:
      seen.append(here)
    rec = {"seconds": float(rec["seconds"]) + time.time() - self.t0,
           "steps": int(rec["steps"]) + steps,
           "machine": host.machine(), "numerics": seen}
    io_util.atomic_write_json(path, rec)


class Progress:
  """The log cadence: the progress line, and the records of metrics.jsonl / TensorBoard."""

  def __init__(self, every: int, num_steps: int, mlog: MetricsLog | None, num_devices: int):
    self.every, self.num_steps, self.mlog, self.num_devices = every, num_steps, mlog, num_devices

  def record(self, done: int, metrics: dict, rate: float, skipped: int) -> dict:
    mh = jax.device_get(metrics)
    rec = {"step": done, **{k: float(v) for k, v in mh.items()}, "steps_per_s": rate,
           "skipped_total": skipped, "num_devices": self.num_devices}
    terms = "  ".join(f"{k[2:]} {float(v):.4f}" for k, v in sorted(mh.items()) if k.startswith("l_"))
    logging.info("step %d/%d  loss %.4f (%s)  |g| %.3f  P %.3f  lr %.2e  %.2f steps/s  ETA %s%s",
                 done, self.num_steps, rec["loss"], terms, rec["grad_norm"], rec["p_teacher"],
                 rec["learning_rate"], rate, fmt_time((self.num_steps - done) / max(rate, 1e-9)),
                 f"  skipped {skipped}" if skipped else "")
    return rec

  def write(self, rec: dict | None) -> None:
    if rec is not None and self.mlog is not None:
      self.mlog.write(rec)

  def close(self) -> None:
    if self.mlog is not None:
      self.mlog.close()


class Saver:
  """Checkpoint policy: every `every` steps and at the end, finite params only, with the
  metadata that makes the workdir self-contained and the data position to resume at."""

  def __init__(self, ckpt, every: int, meta: dict, data: dict):
    self.ckpt, self.every, self.meta, self.data = ckpt, every, meta, data

  def meta_at(self, step: int) -> dict:
    return {**self.meta, "data": {"next_step": step, **self.data}}

  def save(self, done: int, state, rng) -> None:
    if not finite_tree(state.params):
      raise NonFiniteError(f"step {done}: parameters are not finite; not saved")
    self.ckpt.save(done, state, rng, self.meta_at(done))

  def on_interrupt(self, state, rng, signum: int) -> None:
    """Save the current step (when finite and not saved yet), then raise Interrupted."""
    saved, step = self.ckpt.latest_step(), int(state.step)
    if saved != step and finite_tree(state.params):
      self.ckpt.save(step, state, rng, self.meta_at(step))
      saved = step
    raise Interrupted(f"interrupted at step {step}; saved step {saved}; run the same "
                      f"command to resume", 128 + signum)


class BestVal:
  """Validation every `every` steps and at the end; the lowest finite val error is saved to
  the best-val checkpointer (`checkpoint.best_checkpointer`) with its error in the metadata."""

  def __init__(self, validate: Callable[[Any], float], every: int, best_ckpt, saver: Saver):
    self.validate, self.every, self.ckpt, self.saver = validate, every, best_ckpt, saver
    self.best = float("inf")
    if best_ckpt is not None and best_ckpt.latest_step() is not None:
      self.best = float(best_ckpt.read_meta()["val_error"])

  def run(self, done: int, state, rng, rec: dict | None) -> dict:
    val = self.validate(state.params)
    logging.info("step %d: val error %.4f (best %.4f)", done, val, min(val, self.best))
    if val < self.best and np.isfinite(val):
      self.best = val
      self.ckpt.save(done, state, rng, {**self.saver.meta_at(done), "val_error": val})
    return dict(rec or {"step": done}, val_error=val)


class FiniteWatch:
  """The non-finite policy without a host sync per step (docs/training.md "Guards").

  Each step's loss and gradient norm update, on the device, the first step at which
  either was non-finite (and, with `on_nonfinite="skip"`, the count of skipped
  updates, which the step itself already dropped). `check` reads them: it runs
  before every log line, validation and save, so a non-finite run stops naming the
  first bad step before anything of it is written.
  """

  def __init__(self, skip: bool):
    self.skip = skip
    self.first_bad = jnp.zeros((), jnp.int32)
    self.bad_loss = jnp.zeros((), jnp.float32)
    self.bad_gnorm = jnp.zeros((), jnp.float32)
    self.num_skipped = jnp.zeros((), jnp.int32)

  @staticmethod
  @jax.jit
  def _update(first_bad, bad_loss, bad_gnorm, num_skipped, done, loss, gnorm, skipped):
    loss, gnorm = loss.astype(jnp.float32), gnorm.astype(jnp.float32)
    new = (first_bad == 0) & ~(jnp.isfinite(loss) & jnp.isfinite(gnorm))
    return (jnp.where(new, jnp.asarray(done, jnp.int32), first_bad), jnp.where(new, loss, bad_loss),
            jnp.where(new, gnorm, bad_gnorm), num_skipped + jnp.asarray(skipped, jnp.int32))

  def update(self, done: int, m: dict) -> None:
    # One jitted call and no eager ops: Python scalars and the step's outputs go in as
    # they are (docs/performance.md, eleventh round).
    self.first_bad, self.bad_loss, self.bad_gnorm, self.num_skipped = self._update(
        self.first_bad, self.bad_loss, self.bad_gnorm, self.num_skipped, done,
        m["loss"], m["grad_norm"], m.get("skipped", 0))

  def skipped(self) -> int:
    return int(self.num_skipped)

  def check(self, ckpt) -> None:
    bad = int(self.first_bad)
    if bad and not self.skip:
      raise NonFiniteError(
          f"non-finite training at step {bad} (loss {float(self.bad_loss)}, |g| "
          f"{float(self.bad_gnorm)}); nothing of this state was saved, the last good checkpoint "
          f"is step {ckpt.latest_step()} in {ckpt.directory}. Lower train.learning_rate, set "
          f"train.grad_clip, or train.on_nonfinite='skip'")


class StopOnSignal:
  """SIGINT / SIGTERM set a flag (the loop finishes its step, saves, and stops) instead of
  raising inside orbax or a jitted call; the previous handlers come back afterwards."""

  def __init__(self):
    import signal
    import threading
    self.received, self._old = 0, {}
    if threading.current_thread() is threading.main_thread():
      for sig in (signal.SIGINT, signal.SIGTERM):
        self._old[sig] = signal.signal(sig, self._handle)

  def _handle(self, signum, frame):
    del frame
    self.received = int(signum)

  def restore(self) -> None:
    import signal
    for sig, h in self._old.items():
      signal.signal(sig, h)
    self._old = {}
