"""`train_and_evaluate(config, workdir)`: the experiment loop the `experiments/` mains call.

Build data -> normaliser (fitted on the train split, or restored from the
workdir's checkpoint) -> model from the reduced layout -> train, resuming from
the latest checkpoint -> evaluate the model and zero-velocity with the
configured protocol -> `workdir/eval/results.{json,md,csv}`.

Nothing here names a dataset or a protocol: both come from registries.
"""
from __future__ import annotations

import dataclasses
import json
import os
import time
from typing import Any, Callable

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np
from absl import logging

from stylepred_jax import io_util, parallel, workdir as wd
from stylepred_jax.checkpoint import Checkpointer, best_checkpointer, selected_checkpointer
from stylepred_jax.config_check import validate
from stylepred_jax.plugins import load_imports
from stylepred_jax.data import build_dataset
from stylepred_jax.data.pipeline import (MartinezSampler, MotionDataset, Normalizer, WindowSampler,
                                         with_label_one_hot)
from stylepred_jax.errors import ConfigError, DataFileError, Interrupted, NonFiniteError
from stylepred_jax.evaluation import evaluate_sets, get_protocol, method_errors
from stylepred_jax.evaluation.common import position_errors
from stylepred_jax.evaluation import report
from stylepred_jax.evaluation.labelled import window_set as labelled_window_set
from stylepred_jax.layout import FrameLayout, check_layout_matches
from stylepred_jax.models import build_model, is_trainable, model_spec
from stylepred_jax.models.baselines import ZeroVelocity
from stylepred_jax.rollout import make_predict_fn
from stylepred_jax.train_step import RunLength, create_train_state, make_optimizer, make_train_step


@dataclasses.dataclass
class Experiment:
  config: Any
  dataset: MotionDataset
  norm: Normalizer
  layout: FrameLayout  # reduced layout the model sees
  model: nn.Module


def fit_normalizer(config, dataset: MotionDataset) -> Normalizer:
  """Train-split statistics; the root velocity is excluded when `data.root_velocity` is False."""
  exclude = () if config.data.root_velocity else tuple(c for c in dataset.layout.root_vel if c >= 0)
  return Normalizer.fit(dataset.clips["train"], float(config.data.min_std), exclude=exclude,
                        raw=dataset.raw_columns)


def enable_compile_cache(config) -> str | None:
  """Turn on JAX's persistent compilation cache (`config.compile_cache_dir`; docs/performance.md).

  The same train step, rollout and evaluation functions compile once per machine and
  shape, not once per seed, method and resume. Returns the folder (None when off).
  """
  d = config.get("compile_cache_dir", "")
  if d == "none":
    return None
  d = d or os.path.join(os.environ.get("XDG_CACHE_HOME", os.path.expanduser("~/.cache")),
                        "stylepred_jax", "jax_cache")
  os.makedirs(d, exist_ok=True)
  jax.config.update("jax_compilation_cache_dir", d)
  jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
  return d


def checkpoint_meta(workdir: str | None) -> dict | None:
  """Metadata of the latest checkpoint in `workdir`, or None."""
  if not workdir or not os.path.isdir(os.path.join(workdir, "checkpoints")):
    return None
  ck = Checkpointer(workdir)
  try:
    return ck.read_meta() if ck.latest_step() is not None else None
  finally:
    ck.close()


def setup(config, workdir: str | None = None) -> Experiment:
  """Validate the config, load the data, get the normaliser, build the model.

  With a `workdir` that holds a checkpoint, the normaliser is the one stored
  in it (never refitted), and it must describe the same columns as the data.
  """
  load_imports(config)
  validate(config)
  enable_compile_cache(config)
  dataset = build_dataset(config.data)
  check_layout_matches(config.data.layout, dataset.layout, config.data.name)
  if dataset.missing_files:
    msg = (f"{len(dataset.missing_files)} expected files of dataset {dataset.name!r} are missing: "
           + ", ".join(dataset.missing_files[:8]) + (" ..." if len(dataset.missing_files) > 8 else ""))
    if config.data.require_all:
      raise DataFileError(msg + " (config.data.require_all=True)")
    logging.warning(msg)
  for rec in dataset.skipped_files:
    logging.warning("skipped (config.data.on_bad_file='skip'): %s: %s", rec["file"], rec["reason"])
  if dataset.skipped_files:
    logging.warning("%d files of dataset %r were skipped", len(dataset.skipped_files), dataset.name)
  for split in ("train", "test"):
    if not dataset.clips[split]:
      where = config.data.root if "root" in config.data else "(generated)"
      raise DataFileError(f"dataset {dataset.name!r}: the {split!r} split has no clips "
                          f"under {where} ({len(dataset.missing_files)} expected files not found)")
  if config.data.label_one_hot:
    dataset = with_label_one_hot(dataset)
  meta = checkpoint_meta(workdir)
  if meta is not None and "normalizer" in meta:
    norm = Normalizer.from_state_dict(meta["normalizer"])
    if norm.mean.shape != (dataset.layout.dim,):
      raise ConfigError(f"{workdir}: its checkpoint's normaliser has {norm.mean.shape[0]} columns, "
                        f"the data now {dataset.layout.dim}")
  else:
    norm = fit_normalizer(config, dataset)
  layout = norm.reduced_layout(dataset.layout)
  model = build_model(config.model, layout)
  return Experiment(config, dataset, norm, layout, model)


def example_input(exp: Experiment) -> jnp.ndarray:
  dim = int(exp.model.dim) if model_space(exp) == "xyz" else exp.layout.dim
  return jnp.zeros((1, exp.model.num_cond, dim), jnp.float32)


def _fmt_time(s: float) -> str:
  s = int(max(s, 0))
  return f"{s // 3600}h{s % 3600 // 60:02d}m{s % 60:02d}s" if s >= 3600 else f"{s // 60}m{s % 60:02d}s"


def model_space(exp: Experiment) -> str:
  """"frames" (normalised frames of the data's layout) or "xyz" (H3.6M joint positions, m)."""
  space = getattr(exp.model, "space", "frames")
  if space == "xyz" and exp.dataset.positions is None:
    raise ConfigError(f"config.model.name={exp.config.model.name!r} predicts joint positions, "
                      f"and dataset {exp.dataset.name!r} (config.data.name) has none "
                      f"(a dataset with a 3D protocol sets MotionDataset.positions)")
  return space


def training_clips(exp: Experiment, split: str = "train") -> list[np.ndarray]:
  """The split's clips as the model trains on them: normalised frames, or joint positions."""
  if model_space(exp) == "xyz":
    return [exp.dataset.positions(x) for x in exp.dataset.clips[split]]
  return [exp.norm.normalize(x) for x in exp.dataset.clips[split]]


def make_sampler(exp: Experiment) -> WindowSampler:
  c = exp.config
  clips = training_clips(exp)
  cls = MartinezSampler if c.train.sampler == "martinez" else WindowSampler
  return cls(clips, exp.dataset.labels["train"], int(c.model.num_cond) + int(c.train.unroll),
             int(c.train.batch_size), seed=int(c.seed))


def run_length(config, steps_per_pass: int) -> RunLength:
  """The run: `num_steps` if set, else num_epochs x steps_per_epoch (0: one data pass)."""
  t = config.train
  epochs = int(t.num_epochs)
  if int(t.num_steps) > 0:
    return RunLength(int(t.num_steps), epochs)
  return RunLength(epochs * (int(t.steps_per_epoch) or steps_per_pass), epochs)


def describe(exp: Experiment) -> dict:
  """The checkpoint metadata that makes a workdir self-contained (docs/workdir.md)."""
  ds = exp.dataset
  return {"config": wd.config_dict(exp.config), "normalizer": exp.norm.state_dict(),
          "layout": ds.layout.to_dict(), "model_layout": exp.layout.to_dict(),
          "dataset": {"name": ds.name, "fps": ds.fps, "label_names": list(ds.label_names),
                      "label_one_hot": ds.label_one_hot, "raw_columns": list(ds.raw_columns)}}


def resolve_loss(config) -> str:
  return model_spec(config.model.name).loss if config.train.loss == "auto" else config.train.loss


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


def _finite_tree(tree) -> bool:
  return all(bool(np.isfinite(np.asarray(x)).all()) for x in jax.tree_util.tree_leaves(tree))


class Validator:
  """Val-split error for checkpoint choice: mean Euler error over the horizon on val windows."""

  def __init__(self, exp: Experiment):
    c = exp.config
    if not exp.dataset.clips["val"]:
      raise ConfigError(f"config.train.val_every > 0 but dataset {exp.dataset.name!r} has no "
                        f"val clips (H3.6M: set config.data.val_subjects)")
    self.ws = labelled_window_set(exp.dataset, "val", int(c.train.val_windows), int(c.eval.past),
                                  int(c.eval.horizon), int(c.eval.seed), bool(c.eval.wrap_euler))
    self.exp = exp
    self.space = model_space(exp)
    self.predict = make_predict_fn(exp.model)

  def __call__(self, params) -> float:
    """Mean Euler error (radians) over the horizon; for a position model MPJPE (mm)."""
    e, ws, chunk = self.exp, self.ws, int(self.exp.config.eval.batch_size)
    if self.space == "xyz":
      err = position_errors(self.predict, params, e.norm, "xyz", ws.windows, ws.past, ws.horizon, chunk)
    else:
      err = method_errors(self.predict, params, e.norm, e.dataset.layout, ws.windows, ws.past,
                          ws.horizon, chunk, ws.wrap_euler)
    return float(np.mean(err))


def _workdir_lock(workdir: str):
  """The workdir's exclusive lock (`workdir.WorkdirLock`); taken by the writing process only."""
  import contextlib
  return wd.WorkdirLock(workdir) if parallel.is_writer() else contextlib.nullcontext()


def train(exp: Experiment, workdir: str, stop_after: int | None = None,
          on_step: Callable[[int], None] | None = None):
  """`_train` under the workdir's lock (a second run on the same workdir stops in one line)."""
  wd.ensure_workdir(workdir)
  with _workdir_lock(workdir):
    return _train(exp, workdir, stop_after, on_step)


def _train(exp: Experiment, workdir: str, stop_after: int | None = None,
           on_step: Callable[[int], None] | None = None):
  """Train (or resume) in `workdir`; returns the final TrainState.

  `stop_after` ends the loop early at that global step (as a kill would), for
  resume tests; `on_step(step)` is called after each completed step.
  Non-finite loss or gradients stop the run (NonFiniteError) before anything
  of that state is saved, unless `train.on_nonfinite = "skip"`.
  """
  c = exp.config
  wd.ensure_workdir(workdir)
  wd.check_config(c, workdir, writing=parallel.is_writer())
  wd.check_split(exp.dataset, workdir, writing=parallel.is_writer())
  mesh = parallel.make_mesh(c.mesh.data)
  parallel.check_divides(int(c.train.batch_size), mesh)
  sampler = make_sampler(exp)
  run = run_length(c, sampler.steps_per_pass)
  tx = make_optimizer(c.train, run)
  rng = jax.random.PRNGKey(int(c.seed))
  init_rng, run_rng = jax.random.split(rng)
  state = create_train_state(exp.model, init_rng, example_input(exp), tx)
  ckpt = Checkpointer(workdir, int(c.train.max_to_keep))
  best = best_checkpointer(workdir) if c.train.select == "val" else None
  start, best_val = 0, float("inf")
  if ckpt.latest_step() is not None:
    state, run_rng, meta = ckpt.restore(state, run_rng)
    start = int(state.step)
    if meta.get("data", {}).get("next_step") != start:
      raise RuntimeError(f"checkpoint {ckpt.directory}/{start}: data position "
                         f"{meta.get('data')} does not match step {start}")
    if best is not None and best.latest_step() is not None:
      best_val = float(best.read_meta()["val_error"])
    logging.info("resumed from %s at step %d", ckpt.directory, start)
  state = jax.device_put(state, parallel.replicated(mesh))
  run_rng = jax.device_put(run_rng, parallel.replicated(mesh))
  logging.info("%s", parallel.describe(mesh))
  num_params = sum(x.size for x in jax.tree_util.tree_leaves(state.params))
  logging.info("model %s: %d parameters, loss %s; %d training windows", c.model.name, num_params,
               resolve_loss(c), sampler.num_windows)
  logging.info("run: %d steps of batch %d, K=%d (%.2f data passes of %d steps); the lr and P "
               "schedules count %d epochs of %g steps", run.num_steps, int(c.train.batch_size),
               int(c.train.unroll), run.num_steps / max(sampler.steps_per_pass, 1),
               sampler.steps_per_pass, run.num_epochs, round(run.num_steps / run.num_epochs, 2))
  train_step = make_train_step(exp.model, c.train, run, loss=resolve_loss(c), mesh=mesh)
  validator = Validator(exp) if int(c.train.val_every) > 0 else None
  if stop_after is None and int(c.train.stop_after) > 0:
    stop_after = int(c.train.stop_after)
  end = run.num_steps if stop_after is None else min(run.num_steps, stop_after)
  log_every, ckpt_every = int(c.train.log_every), int(c.train.checkpoint_every)
  mlog = MetricsLog(workdir, start, bool(c.train.tensorboard)) if parallel.is_writer() else None
  meta_static = describe(exp)
  t0, t1, s0, skipped = time.time(), None, start, 0
  batches = sampler.iterate(start)
  signals = _StopOnSignal()
  watch = _FiniteWatch(skip=c.train.on_nonfinite == "skip")
  try:
    for step in range(start, end):
      batch = parallel.put_batch(parallel.process_slice(next(batches)), mesh)
      state, m = train_step(state, batch, run_rng)
      done = step + 1
      if t1 is None:
        jax.block_until_ready(m["loss"])
        t1 = time.time()
        logging.info("first step done in %.1fs (compilation included)", t1 - t0)
      watch.update(done, m)                   # device-side: no host sync per step
      due_log = done % log_every == 0 or done == end
      due_val = validator is not None and (done % int(c.train.val_every) == 0 or done == end)
      due_save = done % ckpt_every == 0 or done == end
      if due_log or due_val or due_save or signals.received:
        watch.check(ckpt)                     # one sync: stops naming the first bad step
        skipped = watch.skipped()
      rec = None
      if due_log:
        mh = jax.device_get(m)
        # Steps/s and ETA from the end of the first (compiling) step on, when there is one.
        rate = ((done - s0 - 1) / max(time.time() - t1, 1e-9) if t1 is not None and done > s0 + 1
                else (done - s0) / max(time.time() - t0, 1e-9))
        rec = {"step": done, **{k: float(v) for k, v in mh.items()}, "steps_per_s": rate,
               "skipped_total": skipped, "num_devices": int(mesh.devices.size)}
        terms = "  ".join(f"{k[2:]} {float(v):.4f}" for k, v in sorted(mh.items()) if k.startswith("l_"))
        logging.info("step %d/%d  loss %.4f (%s)  |g| %.3f  P %.3f  lr %.2e  %.2f steps/s  ETA %s%s",
                     done, run.num_steps, rec["loss"], terms, rec["grad_norm"], rec["p_teacher"],
                     rec["learning_rate"], rate, _fmt_time((run.num_steps - done) / max(rate, 1e-9)),
                     f"  skipped {skipped}" if skipped else "")
      if due_val:
        val = validator(state.params)
        rec = dict(rec or {"step": done}, val_error=val)
        logging.info("step %d: val error %.4f (best %.4f)", done, val, min(val, best_val))
        if val < best_val and np.isfinite(val):
          best_val = val
          best.save(done, state, run_rng, {**meta_static, "val_error": val,
                                           "data": {"next_step": done, "seed": int(c.seed)}})
      if rec is not None and mlog is not None:
        mlog.write(rec)
      if due_save:
        if not _finite_tree(state.params):
          raise NonFiniteError(f"step {done}: parameters are not finite; not saved")
        ckpt.save(done, state, run_rng, {**meta_static,
                                         "data": {"next_step": done, "seed": int(c.seed),
                                                  "steps_per_pass": sampler.steps_per_pass}})
      if on_step is not None:
        on_step(done)
      if signals.received:
        break
    if signals.received:
      saved = ckpt.latest_step()
      if saved != int(state.step) and _finite_tree(state.params):
        saved = int(state.step)
        ckpt.save(saved, state, run_rng, {**meta_static,
                                          "data": {"next_step": saved, "seed": int(c.seed),
                                                   "steps_per_pass": sampler.steps_per_pass}})
      raise Interrupted(f"interrupted at step {int(state.step)}; saved step {saved}; run the same "
                        f"command to resume", 128 + signals.received)
  finally:
    signals.restore()
    if mlog is not None:
      mlog.close()
    ckpt.close()
    if best is not None:
      best.close()
    if parallel.is_writer():
      _add_train_time(workdir, time.time() - t0, int(state.step) - s0)
  return state


class _FiniteWatch:
  """The non-finite policy without a host sync per step (docs/training.md "Non-finite").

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
    new = (first_bad == 0) & ~(jnp.isfinite(loss) & jnp.isfinite(gnorm))
    return (jnp.where(new, done, first_bad), jnp.where(new, loss, bad_loss),
            jnp.where(new, gnorm, bad_gnorm), num_skipped + skipped)

  def update(self, done: int, m: dict) -> None:
    skipped = m["skipped"] if "skipped" in m else jnp.zeros((), jnp.int32)
    self.first_bad, self.bad_loss, self.bad_gnorm, self.num_skipped = self._update(
        self.first_bad, self.bad_loss, self.bad_gnorm, self.num_skipped,
        jnp.asarray(done, jnp.int32), m["loss"].astype(jnp.float32),
        m["grad_norm"].astype(jnp.float32), jnp.asarray(skipped, jnp.int32))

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


class _StopOnSignal:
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


def _add_train_time(workdir: str, seconds: float, steps: int) -> None:
  """WORKDIR/train_time.json: wall seconds and steps of training, summed over resumes."""
  path = os.path.join(workdir, "train_time.json")
  rec = {"seconds": 0.0, "steps": 0}
  if os.path.exists(path):
    try:
      rec = io_util.read_json(path)
    except ValueError:
      pass
  rec = {"seconds": float(rec["seconds"]) + seconds, "steps": int(rec["steps"]) + steps,
         "machine": f"{jax.devices()[0].platform} x{jax.device_count()}, {os.cpu_count()} cpus"}
  io_util.atomic_write_json(path, rec)


def _restore_into(exp: Experiment, ck: Checkpointer, step: int | None = None):
  c = exp.config
  # Only the optimiser state's structure matters for the restore target.
  state = create_train_state(exp.model, jax.random.PRNGKey(0), example_input(exp),
                             make_optimizer(c.train, RunLength(1, 1)))
  return ck.restore(state, jax.random.PRNGKey(0), step)


def restore_params(exp: Experiment, workdir: str) -> tuple[Any, dict]:
  """Params of the checkpoint to score, and which: {"step", "selected_by"[, "val_error"]}."""
  c = exp.config
  ck = selected_checkpointer(workdir, c.train.select, int(c.train.max_to_keep))
  state, _, meta = _restore_into(exp, ck)
  info = {"step": int(state.step), "selected_by": c.train.select}
  if c.train.select == "val":
    info["val_error"] = meta.get("val_error")
  ck.close()
  return state.params, info


def released_params(exp: Experiment):
  """(params, checkpoint info) of a model's released weights (`config.model.<name>.weights`), or None."""
  block = exp.config.model.get(exp.config.model.name)
  path = block.get("weights", "") if block is not None and hasattr(block, "get") else ""
  if not path:
    return None
  from stylepred_jax.models.simlpe import load_released
  return load_released(path, exp.model), {"step": None, "selected_by": f"released weights {path}"}


def evaluation_methods(exp: Experiment, params) -> dict[str, tuple[Callable, Any]]:
  c = exp.config
  mesh = parallel.make_mesh(c.mesh.data)
  methods = {}
  if c.model.name != "zero_velocity":
    methods[c.model.name] = (make_predict_fn(exp.model, mesh), params if params is not None else {},
                             getattr(exp.model, "space", "frames"))
  methods["zero_velocity"] = (make_predict_fn(ZeroVelocity(exp.layout), mesh), {})
  return methods


def evaluate(exp: Experiment, workdir: str, params=None, checkpoint: dict | None = None) -> dict:
  """`_evaluate` under the workdir's lock."""
  wd.ensure_workdir(workdir)
  with _workdir_lock(workdir):
    return _evaluate(exp, workdir, params, checkpoint)


def _evaluate(exp: Experiment, workdir: str, params=None, checkpoint: dict | None = None) -> dict:
  """Evaluate the configured model (the selected checkpoint unless `params`) and zero-velocity."""
  c = exp.config
  wd.ensure_workdir(workdir)
  wd.check_config(c, workdir, writing=not is_trainable(c.model))
  wd.check_split(exp.dataset, workdir, writing=not is_trainable(c.model))
  if is_trainable(c.model) and params is None:
    params, checkpoint = released_params(exp) or restore_params(exp, workdir)
  if checkpoint:
    logging.info("scoring checkpoint step %s (selected by %s)", checkpoint["step"],
                 checkpoint["selected_by"])
  t = time.time()
  sets = get_protocol(c.eval.protocol)(exp.dataset, c, "test")
  methods = evaluation_methods(exp, params)
  sets_json, arrays = evaluate_sets(methods, sets, exp.norm,
                                    exp.dataset.layout, int(c.eval.batch_size), int(c.eval.seed))
  res = {"protocol": c.eval.protocol, "dataset": exp.dataset.name, "split": "test",
         "unit": report.UNIT, "methods": list(methods),
         "checkpoint": checkpoint, "missing_files": list(exp.dataset.missing_files),
         "skipped_files": list(exp.dataset.skipped_files),
         "sets": sets_json, "eval_seconds": time.time() - t}
  if parallel.is_writer():
    paths = report.write_results(res, arrays, workdir)
    logging.info("evaluation took %.1fs; wrote %s", res["eval_seconds"], ", ".join(paths.values()))
  return res


def train_and_evaluate(config, workdir: str) -> dict:
  exp = setup(config, workdir)
  params, checkpoint = None, None
  if is_trainable(config.model) and (rel := released_params(exp)) is not None:
    params, checkpoint = rel
  elif is_trainable(config.model):
    t = time.time()
    state = train(exp, workdir)
    logging.info("training took %s", _fmt_time(time.time() - t))
    if config.train.select == "last":
      params, checkpoint = state.params, {"step": int(state.step), "selected_by": "last"}
  res = evaluate(exp, workdir, params, checkpoint)
  if parallel.is_writer():
    print(report_markdown(res))
  return res


def report_markdown(res: dict) -> str:
  return report.results_markdown(res)
