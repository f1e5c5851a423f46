"""Speed of the paper-size model against this machine's floor (docs/performance.md).

  python benchmarks/bench_train.py [--steps 20] [--rounds 15] [--kernels fast|plain] [--unroll 10]
      [--no_pipeline] [--no_defer] [--no_reuse_host_memory] [--no_multi_output_fusion]
      [--no_transposed_floor] [--record RUN.json]

Paper-size model (LSTM 1024, D = 32, H = 8, M = 8, |F_s| = 64) on the paper's
81-D Xia frame (25 joints), random frames. Prints, for the train step (batch
32, K unrolled steps, Adam) and the eval rollout (256 sequences x 25 steps):

  * time, steps/s or sequence-steps/s;
  * the floor: the matmul FLOPs the model needs, each group divided by this
    machine's matmul rate measured *at that group's shape* in this run (the
    best of its operand layouts and of the transposed problem's): recurrent
    LSTM matmuls and their two backward shapes, the GMM layer, and the small
    rest at the best measured rate. Each window is re-encoded from a
    zero LSTM state, so the first cell step of each LSTM has no recurrent
    matmul: 3 recurrent matmuls per window for N = 5, not 5. Three floors: the
    style encoder re-encoding all N frames per step (the count the project
    first published); encoding each new frame once (what the frame cache
    in `StylePred.feed` does); and the second again with the recurrent products at
    the shapes the paper-size rollout runs them (`kernels.pipeline_step`: one
    product of (L - 1) B rows per LSTM and step, whose measured rate is higher
    than at B rows) and, in training, each deferred weight gradient as the one
    product over the unroll that `models/deferred.py` forms. The fraction reached
    is floor / time. The machine's matmul rate drifts by 20-50 % from one minute to
    the next, so the work and its floor are measured in alternating rounds: each
    round times the work (its fastest call, as each matmul rate is the fastest of
    its timings), then re-measures every matmul rate; the line gives the medians,
    a bootstrap 95 % interval of the N-frame median over the rounds, and each
    round's factor (15 rounds: with 5 the interval was 1.20-1.52x for one train
    step, too wide to tell 1.3x from 1.45x; docs/performance.md, fourteenth round);
  * compiled temp memory (XLA memory analysis) and the process's peak RSS;
  * minor page faults per train step and per rollout: with `host.reuse_host_memory`
    (on, as in the experiment mains; `--no_reuse_host_memory` for JAX's defaults) XLA's
    temp buffers stay mapped and the count is ~0; XLA:CPU's multi-output fusion is on
    (`host.fuse_multi_output`, as in the experiment mains; `--no_multi_output_fusion`: off);
  * train steps/s of the CPU-sized synthetic main job (`configs/synthetic.py`);
  * `rnn <name>`: a train step of each recurrent baseline (Martinez protocol shapes,
    hidden 256 and 1024) against its own floor;
  * `loop: A steps/s vs bare step B steps/s (P% of the bare step)`: the training loop
    (`experiment.train`, logging and checkpoints at their defaults) against its jitted
    step in a tight loop, for the main job and for its paper-size model (`--loop_steps`).

`--record RUN.json` also writes the run's numbers (every round's factors, the intervals, the
GEMM rates, `host.numerics()`, the checkout's commit, the printed lines) atomically as JSON.
One run's interval covers its own rounds, not the machine's drift between runs, which moved a
run's median by more than that interval's width (docs/performance.md, fourteenth and
twenty-fourth rounds); pool several runs with `python benchmarks/pool_bench.py RUN ...` for an
interval over runs.

FLOPs are analytic: XLA's cost analysis counts a scan body once.
"""
from __future__ import annotations

import argparse
import resource
import statistics
import sys
import time
from pathlib import Path
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from stylepred_jax import host, io_util  # noqa: E402
from stylepred_jax.configs import base as base_config  # noqa: E402
from stylepred_jax.layout import paper_layout  # noqa: E402
from stylepred_jax.models import build_model, kernels  # noqa: E402
from stylepred_jax.rollout import make_predict_fn  # noqa: E402
from stylepred_jax.train_step import RunLength, create_train_state, make_optimizer, make_train_step  # noqa: E402


def _time(fn, *args, reps: int, rounds: int = 3) -> float:
  """Best-of-`rounds` mean seconds per call, after a warm-up call."""
  jax.block_until_ready(fn(*args))
  best = float("inf")
  for _ in range(rounds):
    t = time.perf_counter()
    for _ in range(reps):
      out = fn(*args)
    jax.block_until_ready(out)
    best = min(best, (time.perf_counter() - t) / reps)
  return best


_RATES: dict[tuple[int, int, int], float] = {}
_TRANSPOSED_PROBLEM = True      # --no_transposed_floor: the eighth round's floor, for comparison


def _layouts_seconds(m: int, k: int, n: int) -> float:
  """Best seconds of an (m, k) @ (k, n) float32 product over its three operand layouts
  (A B, A (B^T)^T, (A^T)^T B), which XLA:CPU runs at different rates."""
  a = jax.random.normal(jax.random.PRNGKey(0), (m, k))
  b = jax.random.normal(jax.random.PRNGKey(1), (k, n))
  reps = max(3, int(2e9 // (2 * m * k * n)))
  forms = ((jnp.dot, a, b),
           (lambda x, yt: jnp.einsum("mk,nk->mn", x, yt), a, jnp.asarray(b.T)),
           (lambda xt, y: jnp.einsum("km,kn->mn", xt, y), jnp.asarray(a.T), b))
  return min(_time(jax.jit(f), x, y, reps=reps) for f, x, y in forms)


def matmul_seconds(m: int, k: int, n: int) -> float:
  """Measured seconds of one (m, k) @ (k, n) float32 product on this machine: the best of
  its operand layouts and those of the transposed problem (B^T A^T)^T, whose rates differ
  on XLA:CPU most for few rows (docs/performance.md, ninth round)."""
  if (m, k, n) not in _RATES:
    t = _layouts_seconds(m, k, n)
    _RATES[(m, k, n)] = min(t, _layouts_seconds(n, k, m)) if _TRANSPOSED_PROBLEM else t
  return _RATES[(m, k, n)]


def groups(m, layout, batch: int, frames_encoded: int,
           pipelined: bool = False) -> dict[str, tuple[float, tuple[int, int, int]]]:
  """Forward matmul FLOPs of one prediction step by group, with the shape that sets its rate.

  `frames_encoded`: frames the style encoder encodes per step (N, or 1 with the cache).
  `pipelined`: the recurrent products at the shapes `kernels.pipeline_step` runs them
  (one product of (L - 1) * batch rows per LSTM) instead of one per window and step.
  """
  n, j = m.num_cond, len(layout.token_joints)
  d, q, h = m.token_dim, m.qkv_dim, m.num_heads
  hd = q // h
  lh, lin, dout = m.lstm_hidden, len(layout.root_columns), layout.dim
  lat = m.num_components * m.latent_dim + m.num_components
  l1, l2 = (n + 1) // 2, n // 2
  recurrent = (l1 - 1) + (l2 - 1)                             # zero-state first steps
  out = {"lstm_recurrent": (2.0 * batch * recurrent * lh * 4 * lh, (batch, lh, 4 * lh))}
  if pipelined:
    out = {f"lstm{k}_recurrent": (2.0 * batch * (steps - 1) * lh * 4 * lh, ((steps - 1) * batch, lh, 4 * lh))
           for k, steps in ((1, l1), (2, l2)) if steps > 1}
  out["gmm"] = (2.0 * batch * n * j * d * lat, (batch, n * j * d, lat))
  rest = 2 * n * lin * 4 * lh + 2 * 2 * lh * m.temporal_dim   # LSTM inputs, F_t
  f = frames_encoded * j
  rest += 2 * f * (3 * 3 * q + q * d) + 2 * 2 * f * h * j * hd   # fused QKV, W^O, scores, sum
  p1, p2 = m.pred_hidden
  rest += 2 * ((m.latent_dim + m.temporal_dim) * p1 + p1 * p2 + p2 * dout)
  out["rest"] = (float(batch * rest), (1024, 1024, 1024))
  return out


def floor_seconds(g, train: bool, steps: int, deferred: bool = False) -> float:
  """Floor of `steps` prediction steps; training adds the two backward matmuls of each.

  `deferred`: each group's dW as one product over the `steps` (`models/deferred.py`:
  (k, steps * m) @ (steps * m, n)) instead of one per step.
  """
  t = 0.0
  for name, (flops, (mm, kk, nn)) in g.items():
    per = flops / (2.0 * mm * kk * nn)                           # matmuls of that shape
    if name == "rest":
      rate = 2.0 * mm * kk * nn / matmul_seconds(mm, kk, nn)
      t += steps * (3 if train else 1) * flops / rate
      continue
    t += steps * per * matmul_seconds(mm, kk, nn)
    if train:                                                    # dX = dY W^T, dW = X^T dY
      t += steps * per * matmul_seconds(mm, nn, kk)
      t += per * matmul_seconds(kk, steps * mm, nn) if deferred else steps * per * matmul_seconds(kk, mm, nn)
  return t


def paired_rounds(work, floors, rounds: int) -> tuple[float, list[float], list[list[float]]]:
  """(median seconds, median floors, per-round factors): each round times `work()` and then
  re-measures the matmul rates behind each of the `floors()`, so a round's factor
  time / floor compares the two in the same phase of the machine."""
  times, fls = [], []
  for _ in range(rounds):
    times.append(work())
    _RATES.clear()
    fls.append([f() for f in floors])
  factors = [[t / f for f in fl] for t, fl in zip(times, fls)]
  med_fl = [statistics.median(col) for col in zip(*fls)]
  return statistics.median(times), med_fl, factors


def median_interval(values: list[float], draws: int = 4000) -> tuple[float, float]:
  """Percentile-bootstrap 95 % interval of the median of `values` (the paired rounds' factors,
  the independent units here); seeded, so the same rounds always give the same interval."""
  v = np.asarray(values, np.float64)
  idx = np.random.default_rng(0).integers(0, len(v), (draws, len(v)))
  meds = np.median(v[idx], axis=1)
  return float(np.percentile(meds, 2.5)), float(np.percentile(meds, 97.5))


def _commit() -> str | None:
  """This checkout's commit ("<hash>+" with uncommitted changes), None outside a git checkout."""
  import subprocess
  root = Path(__file__).resolve().parents[1]
  try:
    head = subprocess.run(["git", "-C", str(root), "rev-parse", "--short", "HEAD"], check=True,
                          capture_output=True, text=True).stdout.strip()
    dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                           check=True, capture_output=True, text=True).stdout.strip()
  except (OSError, subprocess.CalledProcessError):
    return None
  return head + ("+" if dirty else "")


def _record(seconds: float, floors: list[float], factors: list[list[float]]) -> dict:
  """A `paired_rounds` result as `--record` writes it: the median ms, the median floors (ms),
  every round's factors against each floor, and the bootstrap interval of the N-frame median."""
  return {"ms": seconds * 1e3, "floors_ms": [f * 1e3 for f in floors], "factors": factors,
          "interval": list(median_interval([r[0] for r in factors]))}


class PaperTrainSetup(NamedTuple):
  model: Any
  layout: Any
  state: Any
  step: Any
  batch: dict
  rng: jax.Array


def paper_train_setup(lstm_hidden: int = 1024, kernels_name: str = "fast", unroll: int = 10,
                      batch: int = 32, stateful: bool = True) -> PaperTrainSetup:
  """The paper-size model (base config, 25-joint 81-D frame), its Adam state and jitted train
  step, and one batch of random frames: what this benchmark and `profile_train.py` time.
  `stateful=False`: the window model (every step re-encodes all N frames)."""
  cfg = base_config.get_base_config()
  cfg.model.lstm_hidden = lstm_hidden
  cfg.model.kernels = kernels_name
  cfg.train.unroll = unroll
  layout = paper_layout([f"j{i}" for i in range(25)])
  model = build_model(cfg.model, layout)
  if not stateful:
    model = model.clone(stateful=False)
  n = model.num_cond
  tx = make_optimizer(cfg.train, RunLength(1000, 150))
  state = create_train_state(model, jax.random.PRNGKey(0), jnp.zeros((1, n, layout.dim)), tx)
  step = make_train_step(model, cfg.train, RunLength(1000, 150))
  rng = jax.random.PRNGKey(0)
  frames = jax.random.normal(rng, (batch, n + unroll, layout.dim))
  return PaperTrainSetup(model, layout, state, step, {"frames": frames}, rng)


def _temp_mb(jitted, *args) -> float:
  ma = jitted.lower(*args).compile().memory_analysis()
  return getattr(ma, "temp_size_in_bytes", float("nan")) / 2**20


def bench_main_job(steps: int) -> str:
  """Train steps/s of configs/synthetic.py's model on its own data shape (no data build)."""
  from stylepred_jax.configs import synthetic
  from stylepred_jax.data.synthetic import layout as synthetic_layout
  c = synthetic.get_config()
  layout = synthetic_layout()
  model = build_model(c.model, layout)
  length = model.num_cond + int(c.train.unroll)
  st = create_train_state(model, jax.random.PRNGKey(0), jnp.zeros((1, model.num_cond, layout.dim)),
                          make_optimizer(c.train, RunLength(2000, 150)))
  step = make_train_step(model, c.train, RunLength(2000, 150))
  batch = {"frames": jax.random.normal(jax.random.PRNGKey(1), (int(c.train.batch_size), length,
                                                                layout.dim))}
  rng = jax.random.PRNGKey(0)
  st, mt = step(st, batch, rng)
  jax.block_until_ready(mt)
  t = time.perf_counter()
  for _ in range(steps):
    st, mt = step(st, batch, rng)
  jax.block_until_ready(mt)
  dt = (time.perf_counter() - t) / steps
  return (f"main job (configs/synthetic.py: lstm {c.model.lstm_hidden}, batch {c.train.batch_size}, "
          f"K={c.train.unroll}, {layout.dim}-D): {1 / dt:.2f} steps/s ({dt * 1e3:.1f} ms/step); "
          f"{int(c.train.num_steps)} steps ~ {int(c.train.num_steps) * dt / 60:.1f} min")


def bench_rnn(name: str, hidden: int, batch: int, num_cond: int, unroll: int, steps: int,
              rounds: int = 3) -> str:
  """`rnn <name>`: one Martinez-protocol train step of a recurrent baseline against its floor.

  H3.6M frame (102-D), N = 50 conditioning frames, K = 25 (the preset's
  `train.unroll = eval.horizon`), Adam. Floor: every kernel of the param tree
  as a (batch, in) @ (in, out) matmul at this machine's rate for that shape,
  once per time step it runs (recurrent kernels over N - 1 + K steps, the
  output layers over K), times 3 for training (forward, and the two backward
  products at their own shapes). From `rnn_baselines.DEFER_MIN_HIDDEN` on a second
  floor has each recurrent kernel's dW as the one (in, (N - 1 + K) batch) @ (.., out)
  product the deferred training step forms. Work and floor alternate in `rounds`
  paired rounds (`paired_rounds`), as for the paper model.
  """
  from stylepred_jax.configs import h36m as h36m_config
  from stylepred_jax.data.h36m import layout as h36m_layout
  c = h36m_config.get_config()
  c.model.name, c.model.num_cond, c.train.unroll = name, num_cond, unroll
  c.model[name].hidden = hidden
  lay = h36m_layout()
  model = build_model(c.model, lay)
  st = create_train_state(model, jax.random.PRNGKey(0), jnp.zeros((1, num_cond, lay.dim)),
                          make_optimizer(c.train, RunLength(1000, 10)))
  step = make_train_step(model, c.train, RunLength(1000, 10), loss="mse")
  frames = {"frames": jax.random.normal(jax.random.PRNGKey(1), (batch, num_cond + unroll, lay.dim))}
  rng = jax.random.PRNGKey(0)
  st, m = step(st, frames, rng)
  jax.block_until_ready(m)
  box, reps = [st], max(1, steps // 3)

  def work() -> float:
    """The faster of two runs of `reps` steps, seconds a step."""
    best = float("inf")
    for _ in range(2):
      t = time.perf_counter()
      for _ in range(reps):
        box[0], mt = step(box[0], frames, rng)
      jax.block_until_ready(mt)
      best = min(best, (time.perf_counter() - t) / reps)
    return best

  defers = bool(getattr(model, "defers_weight_grads", False))

  def floor(deferred: bool = False) -> float:
    total = 0.0
    for path, w in jax.tree_util.tree_flatten_with_path(box[0].params)[0]:
      if w.ndim != 2:
        continue
      key = jax.tree_util.keystr(path)
      recurrent = not ("out" in key or "mlp" in key)
      uses = num_cond - 1 + unroll if recurrent else unroll
      i, o = w.shape
      dw = (matmul_seconds(i, uses * batch, o) if deferred and recurrent
            else uses * matmul_seconds(i, batch, o))
      total += uses * (matmul_seconds(batch, i, o) + matmul_seconds(batch, o, i)) + dw
    return total

  floors = [floor, lambda: floor(True)] if defers else [floor]
  dt, fl, fac = paired_rounds(work, floors, rounds)
  shapes_run = (f" / {fl[1] * 1e3:.1f} ms with each recurrent dW as the one product over the "
                f"{num_cond - 1 + unroll} steps that it runs as (models/deferred.py): "
                f"{statistics.median(f[1] for f in fac):.2f}x") if defers else ""
  return (f"rnn {name} (hidden {hidden}, batch {batch}, N={num_cond}, K={unroll}, 102-D): "
          f"{dt * 1e3:.1f} ms/step ({1 / dt:.1f} steps/s); floor {fl[0] * 1e3:.1f} ms: "
          f"{statistics.median(f[0] for f in fac):.2f}x the floor{shapes_run} (medians of {rounds} "
          f"paired rounds; per round: {' '.join(f'{f[0]:.2f}' for f in fac)})")


def bench_loop(lstm_hidden: int | None, steps: int, rounds: int = 5) -> str:
  """`loop: A steps/s vs bare step B steps/s (P% of the bare step)` for the synthetic main job.

  The loop is `experiment.train` with logging and checkpointing at the config's
  defaults (steps/s from its last record, which leaves out the compiling first
  step); the bare step is the same jitted step on one batch in a tight loop, for as
  many steps. The two alternate `rounds` times (this machine's speed drifts by
  10-20 % from one minute to the next); the line gives the medians.
  """
  import json
  import os
  import tempfile
  from stylepred_jax import experiment
  from stylepred_jax.configs import synthetic
  c = synthetic.get_config()
  if lstm_hidden:
    c.model.lstm_hidden = lstm_hidden
  c.train.num_steps = steps
  exp = experiment.setup(c)
  sampler = experiment.make_sampler(exp)
  run = experiment.run_length(c, sampler.steps_per_pass)
  state = create_train_state(exp.model, jax.random.PRNGKey(0), experiment.example_input(exp),
                             make_optimizer(c.train, run))
  step = make_train_step(exp.model, c.train, run, loss=experiment.resolve_loss(c))
  batch = {k: jnp.asarray(v) for k, v in next(sampler.iterate(0)).items()}
  rng = jax.random.PRNGKey(0)
  state, m = step(state, batch, rng)
  jax.block_until_ready(m)
  loops, bares = [], []
  for _ in range(rounds):
    with tempfile.TemporaryDirectory() as wd:
      experiment.train(exp, wd)
      recs = [json.loads(l) for l in open(os.path.join(wd, "metrics.jsonl"))]
    loops.append(recs[-1]["steps_per_s"])
    t = time.perf_counter()
    for _ in range(steps - 1):                   # as many steps as the loop's rate counts
      state, m = step(state, batch, rng)
    jax.block_until_ready(m)
    bares.append((steps - 1) / (time.perf_counter() - t))
  loop, bare = statistics.median(loops), statistics.median(bares)
  ratios = " ".join(f"{100 * a / b:.0f}" for a, b in zip(loops, bares))
  return (f"loop ({'synthetic main job' if not lstm_hidden else f'synthetic, lstm {lstm_hidden}'}, "
          f"{steps} steps, log every {c.train.log_every}, checkpoint every {c.train.checkpoint_every}): "
          f"{loop:.2f} steps/s vs bare step {bare:.2f} steps/s ({100 * loop / bare:.0f}% of the bare step; "
          f"rounds {ratios} %)")


def main():
  ap = argparse.ArgumentParser()
  ap.add_argument("--steps", type=int, default=20)
  ap.add_argument("--lstm_hidden", type=int, default=1024)
  ap.add_argument("--unroll", type=int, default=10)
  ap.add_argument("--train_batch", type=int, default=32)
  ap.add_argument("--rollout_batch", type=int, default=256)
  ap.add_argument("--horizon", type=int, default=25)
  ap.add_argument("--kernels", default="fast", choices=("fast", "plain"))
  ap.add_argument("--no_cache", action="store_true",
                  help="roll out as a window model (re-encode all N frames per step)")
  ap.add_argument("--no_pipeline", action="store_true",
                  help="LSTMs re-run per window in the rollout (kernels.PIPELINE_MIN_HIDDEN off)")
  ap.add_argument("--no_defer", action="store_true",
                  help="weight gradients per unrolled step (models/deferred.py off)")
  ap.add_argument("--rounds", type=int, default=15,
                  help="paired rounds of work and floor (5 gave a 95 %% interval of the median 0.3x wide)")
  ap.add_argument("--no_reuse_host_memory", action="store_true",
                  help="JAX's and glibc's defaults (config.reuse_host_memory=False; host.py)")
  ap.add_argument("--no_multi_output_fusion", action="store_true",
                  help="XLA:CPU's default fusion (config.multi_output_fusion=False; host.py)")
  ap.add_argument("--skip_main_job", action="store_true")
  ap.add_argument("--skip_rnn", action="store_true", help="no lines for the RNN baselines")
  ap.add_argument("--no_transposed_floor", action="store_true",
                  help="price each product at its own operand layouts only (the floor before the ninth round)")
  ap.add_argument("--record", default=None,
                  help="also write the run's numbers as JSON here (benchmarks/pool_bench.py pools runs)")
  ap.add_argument("--loop_steps", type=int, default=200, help="steps of each loop measurement (0: skip)")
  args = ap.parse_args()
  if args.record and not Path(args.record).resolve().parent.is_dir():
    ap.error(f"--record {args.record}: its folder {Path(args.record).resolve().parent} does not exist")
  # As the experiment mains run (config.reuse_host_memory), before any JAX computation.
  hostmem = {} if args.no_reuse_host_memory else host.reuse_host_memory()
  mof = False if args.no_multi_output_fusion else host.fuse_multi_output()
  global _TRANSPOSED_PROBLEM
  _TRANSPOSED_PROBLEM = not args.no_transposed_floor

  if args.no_pipeline:
    kernels.PIPELINE_MIN_HIDDEN = 2**31
  if args.no_defer:
    from stylepred_jax.models import stylepred
    stylepred.StylePred.defers_weight_grads = property(lambda self: False)
  model, layout, state, step, batch, rng = paper_train_setup(
      args.lstm_hidden, args.kernels, args.unroll, args.train_batch, stateful=not args.no_cache)
  n, k = model.num_cond, args.unroll
  nparams = sum(x.size for x in jax.tree_util.tree_leaves(state.params))

  train_mem = _temp_mb(step, state, batch, rng)
  state, m = step(state, batch, rng)
  jax.block_until_ready(m)
  box = [state]

  def best_call(fn, reps: int) -> float:
    """The fastest of `reps` calls, each timed to completion (the least disturbed, as the
    floor's matmul rates are)."""
    best = float("inf")
    for _ in range(reps):
      t = time.perf_counter()
      jax.block_until_ready(fn())
      best = min(best, time.perf_counter() - t)
    return best

  def train_call():
    box[0], mt = step(box[0], batch, rng)
    return mt

  predict = make_predict_fn(model)
  seeds = jax.random.normal(rng, (args.rollout_batch, n, layout.dim))
  roll_jit = jax.jit(lambda p, s: predict(p, s, args.horizon))
  roll_mem = _temp_mb(roll_jit, state.params, seeds)
  jax.block_until_ready(roll_jit(state.params, seeds))

  train_work = lambda: best_call(train_call, max(2, args.steps // args.rounds))
  roll_work = lambda: best_call(lambda: roll_jit(box[0].params, seeds), 2)

  tb, rb = args.train_batch, args.rollout_batch
  piped = model.stateful and model.pipelines_lstm
  deferred = model.defers_weight_grads
  train_floors = [lambda: floor_seconds(groups(model, layout, tb, n), True, k),
                  lambda: floor_seconds(groups(model, layout, tb, 1), True, k),
                  lambda: floor_seconds(groups(model, layout, tb, 1, piped), True, k, deferred)]
  roll_floors = [lambda: floor_seconds(groups(model, layout, rb, n), False, args.horizon),
                 lambda: floor_seconds(groups(model, layout, rb, 1), False, args.horizon),
                 lambda: floor_seconds(groups(model, layout, rb, 1, piped), False, args.horizon)]
  dt_train, fl_train, fac_train = paired_rounds(train_work, train_floors, args.rounds)
  dt_roll, fl_roll, fac_roll = paired_rounds(roll_work, roll_floors, args.rounds)
  faults = {}
  for name, work in (("train", train_call), ("rollout", lambda: roll_jit(box[0].params, seeds))):
    f0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    for _ in range(3):
      jax.block_until_ready(work())
    faults[name] = (resource.getrusage(resource.RUSAGE_SELF).ru_minflt - f0) / 3
  rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
  h = args.lstm_hidden

  def factors(fl, fac):
    meds = " / ".join(f"{statistics.median(col):.2f}x" for col in zip(*fac))
    lo, hi = median_interval([r[0] for r in fac])
    return (f"floor {' / '.join(f'{f * 1e3:.0f}' for f in fl)} ms: {meds} the floor "
            f"(medians of {len(fac)} paired rounds; 95 % bootstrap interval of the N-frame "
            f"median {lo:.2f}-{hi:.2f}x; per round vs the 1-frame floor: "
            f"{' '.join(f'{r[1]:.2f}' for r in fac)})")

  lines: list[str] = []

  def emit(line: str) -> None:
    print(line, flush=True)
    lines.append(line)

  emit(f"device: {host.machine()}  jax {jax.__version__}  "
       f"kernels={args.kernels}{' no_cache' if args.no_cache else ''}"
       f"{' no_pipeline' if args.no_pipeline else ''}{' no_defer' if args.no_defer else ''}"
       f"{' no_transposed_floor' if args.no_transposed_floor else ''}  "
       f"host memory reused: {all(hostmem.values()) if hostmem else False}  "
       f"multi-output fusion: {mof}")
  emit(f"model: paper size, lstm_hidden={h}, {nparams / 1e6:.2f} M params, frame 81-D (25 joints), N={n}")
  emit("floors: N frames encoded / 1 frame / 1 frame with the products at the shapes run")
  emit(f"train  : batch {tb}, K={k}: {1 / dt_train:.2f} steps/s ({dt_train * 1e3:.1f} ms/step); "
       f"{factors(fl_train, fac_train)}; compiled temp {train_mem:.0f} MiB; "
       f"{faults['train']:.0f} page faults/step")
  emit(f"rollout: batch {rb} x {args.horizon} steps: {dt_roll * 1e3:.0f} ms, "
       f"{rb * args.horizon / dt_roll:.0f} sequence-steps/s; {factors(fl_roll, fac_roll)}; "
       f"compiled temp {roll_mem:.0f} MiB; {faults['rollout']:.0f} page faults/call")
  gemm = {}
  for shape in ((tb, h, 4 * h), (tb, 4 * h, h), (h, tb, 4 * h), (rb, h, 4 * h)):
    name = "x".join(map(str, shape))
    gemm[name] = 2 * shape[0] * shape[1] * shape[2] / matmul_seconds(*shape) / 1e9
    emit(f"matmul : {name}: {gemm[name]:.0f} GFLOP/s")
  if not args.skip_main_job:
    emit(bench_main_job(max(5, args.steps)))
  if not args.skip_rnn:
    for name in ("seq2seq", "tprnn"):
      for hidden in (256, 1024):
        emit(bench_rnn(name, hidden, 16, 50, 25, max(3, args.steps // 2)))
  if args.loop_steps:
    emit(bench_loop(None, args.loop_steps))
    emit(bench_loop(args.lstm_hidden, max(40, args.loop_steps // 5)))
  emit(f"peak RSS: {rss:.0f} MiB")
  if args.record:
    io_util.atomic_write_json(args.record, {
        "machine": host.machine(), "numerics": host.numerics(), "jax": jax.__version__,
        "commit": _commit(),
        "finished": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "args": vars(args),
        "floors": ["N frames", "1 frame", "shapes run"],
        "train": _record(dt_train, fl_train, fac_train), "rollout": _record(dt_roll, fl_roll, fac_roll),
        "gemm_gflops": gemm, "lines": lines})


if __name__ == "__main__":
  main()
