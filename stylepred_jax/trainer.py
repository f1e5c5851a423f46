"""`train_and_evaluate(config, workdir)`: the experiment loop the `experiments/` mains call.

Build data -> fit normaliser on the train split -> build the model from the
reduced layout -> train (resuming from the latest checkpoint in `workdir`) ->
evaluate the model and zero-velocity on the test split -> write
`workdir/eval/results.{json,md}`.
"""
from __future__ import annotations

import dataclasses
import json
import os
import time
from typing import Any

import flax.linen as nn
import jax
import jax.numpy as jnp
from absl import logging

from stylepred_jax import evaluation
from stylepred_jax.checkpoint import Checkpointer
from stylepred_jax.config_check import validate
from stylepred_jax.data import build_dataset
from stylepred_jax.data.pipeline import MotionDataset, Normalizer, WindowSampler, with_label_one_hot
from stylepred_jax.layout import FrameLayout, check_layout_matches
from stylepred_jax.models import build_model, is_trainable
from stylepred_jax.models.baselines import ZeroVelocity
from stylepred_jax.rollout import make_predict_fn
from stylepred_jax.train import create_train_state, make_optimizer, make_train_step


@dataclasses.dataclass
class Experiment:
  config: Any
  dataset: MotionDataset
  norm: Normalizer
  layout: FrameLayout  # reduced layout the model sees
  model: nn.Module


def setup(config) -> Experiment:
  """Validate the config, load the data, fit normalisation, build the model."""
  validate(config)
  dataset = build_dataset(config.data)
  check_layout_matches(config.data.layout, dataset.layout, config.data.name)
  if config.data.get("label_one_hot", False):
    dataset = with_label_one_hot(dataset)
  norm = Normalizer.fit(dataset.clips["train"], float(config.data.min_std))
  layout = norm.reduced_layout(dataset.layout)
  model = build_model(config.model, layout)
  return Experiment(config, dataset, norm, layout, model)


def _fmt_time(s: float) -> str:
  s = int(max(s, 0))
  return f"{s // 3600}h{s % 3600 // 60:02d}m{s % 60:02d}s" if s >= 3600 else f"{s // 60}m{s % 60:02d}s"


def make_sampler(exp: Experiment) -> WindowSampler:
  c = exp.config
  clips = [exp.norm.normalize(x) for x in exp.dataset.clips["train"]]
  return WindowSampler(clips, exp.dataset.labels["train"],
                       int(c.model.num_cond) + int(c.train.unroll), int(c.train.batch_size),
                       seed=int(c.seed))


def schedule_lengths(config, sampler: WindowSampler) -> tuple[int, int]:
  """(steps_per_epoch, num_steps) from the config and the data."""
  spe = int(config.train.steps_per_epoch) or sampler.steps_per_epoch
  n = int(config.train.num_steps) or int(config.train.num_epochs) * spe
  return spe, n


def train(exp: Experiment, workdir: str, stop_after: int | None = None):
  """Train (or resume) in `workdir`; returns the final TrainState.

  `stop_after` ends the loop early at that global step (as a kill would), for
  resume tests.
  """
  c = exp.config
  os.makedirs(workdir, exist_ok=True)
  with open(os.path.join(workdir, "config.json"), "w") as f:
    f.write(c.to_json_best_effort(indent=1))
  sampler = make_sampler(exp)
  spe, num_steps = schedule_lengths(c, sampler)
  tx = make_optimizer(c.train, spe)
  rng = jax.random.PRNGKey(int(c.seed))
  init_rng, run_rng = jax.random.split(rng)
  example = jnp.zeros((1, exp.model.num_cond, exp.layout.dim), jnp.float32)
  state = create_train_state(exp.model, init_rng, example, tx)
  ckpt = Checkpointer(workdir, int(c.train.max_to_keep))
  start = 0
  if ckpt.latest_step() is not None:
    state, run_rng, meta = ckpt.restore(state, run_rng)
    start = int(state.step)
    if meta.get("data", {}).get("next_step") != start:
      raise RuntimeError(f"checkpoint {ckpt.directory}/{start}: data position "
                         f"{meta.get('data')} does not match step {start}")
    logging.info("resumed from %s at step %d", ckpt.directory, start)
  num_params = sum(x.size for x in jax.tree_util.tree_leaves(state.params))
  logging.info("model %s: %d parameters; %d windows, %d steps/epoch, %d steps",
               c.model.name, num_params, sampler.num_windows, spe, num_steps)
  train_step = make_train_step(exp.model, c.train, spe)
  end = num_steps if stop_after is None else min(num_steps, stop_after)
  log_every, ckpt_every = int(c.train.log_every), int(c.train.checkpoint_every)
  mlog = open(os.path.join(workdir, "metrics.jsonl"), "a")
  t0, s0 = time.time(), start
  batches = sampler.iterate(start)
  for step in range(start, end):
    batch = next(batches)
    state, m = train_step(state, batch, run_rng)
    done = step + 1
    if done % log_every == 0 or done == end:
      m = jax.device_get(m)
      rate = (done - s0) / max(time.time() - t0, 1e-9)
      rec = {"step": done, **{k: float(v) for k, v in m.items()}, "steps_per_s": rate}
      mlog.write(json.dumps(rec) + "\n")
      mlog.flush()
      logging.info("step %d/%d  loss %.4f (pre %.4f recon %.4f smooth %.4f kl %.4f)  "
                   "|g| %.3f  P %.2f  lr %.2e  %.2f steps/s  ETA %s",
                   done, num_steps, rec["loss"], rec["l_pre"], rec["l_recon"], rec["l_smooth"],
                   rec["l_kl"], rec["grad_norm"], rec["p_teacher"], rec["learning_rate"], rate,
                   _fmt_time((num_steps - done) / max(rate, 1e-9)))
    if done % ckpt_every == 0 or done == end:
      ckpt.save(done, state, run_rng, {"data": {"next_step": done, "seed": int(c.seed),
                                                "steps_per_epoch": sampler.steps_per_epoch}})
  mlog.close()
  ckpt.close()
  return state


def restore_params(exp: Experiment, workdir: str):
  """Params of the latest checkpoint in `workdir` (for evaluation)."""
  c = exp.config
  example = jnp.zeros((1, exp.model.num_cond, exp.layout.dim), jnp.float32)
  # Only the optimiser state's structure matters for the restore target, and it
  # does not depend on the schedule length: no need to build the train sampler.
  state = create_train_state(exp.model, jax.random.PRNGKey(0), example,
                             make_optimizer(c.train, steps_per_epoch=1))
  ckpt = Checkpointer(workdir, int(c.train.max_to_keep))
  if ckpt.latest_step() is None:
    raise FileNotFoundError(f"no checkpoint under {ckpt.directory}; run experiments.train first")
  state, _, _ = ckpt.restore(state, jax.random.PRNGKey(0))
  ckpt.close()
  return state.params


def evaluate(exp: Experiment, workdir: str, params=None) -> dict:
  """Evaluate the configured model (latest checkpoint unless `params`) and zero-velocity."""
  c = exp.config
  methods = {}
  if is_trainable(c.model):
    if params is None:
      params = restore_params(exp, workdir)
    methods[c.model.name] = (make_predict_fn(exp.model), params)
  elif c.model.name != "zero_velocity":
    methods[c.model.name] = (make_predict_fn(exp.model), {})
  methods["zero_velocity"] = (make_predict_fn(ZeroVelocity(exp.layout)), {})
  write_split(exp, workdir)
  if exp.dataset.name == "h36m":
    return _evaluate_h36m(exp, workdir, methods)
  if exp.dataset.name == "stylized":
    return _evaluate_styles(exp, workdir, methods)
  t = time.time()
  res = evaluation.evaluate_labelled(methods, exp.dataset, exp.norm, c.eval)
  res["eval_seconds"] = time.time() - t
  jp, mp = evaluation.write_results(res, workdir)
  logging.info("wrote %s and %s", jp, mp)
  return res


def write_split(exp: Experiment, workdir: str) -> str:
  """`workdir/split.json`: which clip is in which split (to check no test clip is trained on)."""
  os.makedirs(workdir, exist_ok=True)
  path = os.path.join(workdir, "split.json")
  ds = exp.dataset
  with open(path, "w") as f:
    json.dump({"dataset": ds.name, "labels": list(ds.label_names),
               "splits": {k: [{"clip": n, "label": ds.label_names[l]}
                              for n, l in zip(ds.names[k], ds.labels[k])] for k in ds.names}},
              f, indent=1)
  return path


def _evaluate_styles(exp: Experiment, workdir: str, methods) -> dict:
  """Per-style table (paper Table 4) with 8 and 256 windows per style."""
  c = exp.config
  out = {"dataset": exp.dataset.name, "protocols": {}}
  md = []
  for n in tuple(c.eval.windows_per_style):
    ecfg = c.eval.copy_and_resolve_references()
    with ecfg.unlocked():
      ecfg.windows_per_label = int(n)
    t = time.time()
    res = evaluation.evaluate_labelled(methods, exp.dataset, exp.norm, ecfg)
    res["eval_seconds"] = time.time() - t
    out["protocols"][f"styles{n}"] = res
    out["horizons_ms"] = res["horizons_ms"]
    md.append(f"## {n} windows per style\n\n" + evaluation.styles_markdown(res))
  d = os.path.join(workdir, "eval")
  os.makedirs(d, exist_ok=True)
  with open(os.path.join(d, "styles.json"), "w") as f:
    json.dump(out, f, indent=1)
  with open(os.path.join(d, "styles.md"), "w") as f:
    f.write("\n".join(md))
  logging.info("wrote %s/styles.{json,md}", d)
  return out


def _evaluate_h36m(exp: Experiment, workdir: str, methods) -> dict:
  c = exp.config
  out = {}
  for num in tuple(c.eval.h36m_protocols):
    t = time.time()
    res = evaluation.evaluate_h36m(methods, exp.dataset, exp.norm, c.data, c.eval, int(num))
    res["eval_seconds"] = time.time() - t
    jp, mp = evaluation.write_h36m(res, workdir, c.model.name)
    logging.info("srnn%d: %.2fs; wrote %s and %s", num, res["eval_seconds"], jp, mp)
    if res["missing_actions"]:
      logging.warning("actions not evaluated (missing files): %s", res["missing_actions"])
    out[res["protocol"]] = res
  return out


def train_and_evaluate(config, workdir: str) -> dict:
  exp = setup(config)
  params = None
  if is_trainable(config.model):
    t = time.time()
    params = train(exp, workdir).params
    logging.info("training took %s", _fmt_time(time.time() - t))
  res = evaluate(exp, workdir, params)
  print(report_markdown(res))
  return res


def report_markdown(res: dict) -> str:
  """Markdown of whatever `evaluate` returned (labelled results, styles or H3.6M protocols)."""
  if "methods" in res:
    return evaluation.results_markdown(res)
  if "protocols" in res:
    return "\n".join(f"## {k}\n\n" + evaluation.styles_markdown(r) for k, r in res["protocols"].items())
  return "\n".join(evaluation.h36m_markdown(r) for r in res.values())
