"""Speed of the paper-size model: train steps/s, rollout throughput, achieved GFLOP/s.

  python benchmarks/bench_train.py [--steps 20] [--lstm_hidden 1024] [--unroll 10]

Paper-size model (LSTM 1024, D = 32, H = 8, M = 8, |F_s| = 64) on the paper's
81-D Xia frame (25 joints), random frames. Reports:
  * train: steps/s at batch 32 with the K-step scheduled-sampling unroll;
  * rollout: sequences x steps / s for a batch of 256 rolled out 25 steps;
  * achieved GFLOP/s (analytic matmul FLOPs of the model / time; the train
    step counts forward + backward as 3x forward),
    next to this machine's measured matmul rate at the model's LSTM shapes
    (batch x (1024 + in) x 4096) and at 1024^3;
  * compiled temp memory (XLA memory analysis) and the process's peak RSS.
"""
from __future__ import annotations

import argparse
import resource
import time

import jax
import jax.numpy as jnp

from configs.base import get_base_config
from stylepred_jax.layout import paper_layout
from stylepred_jax.models import build_model
from stylepred_jax.rollout import make_predict_fn
from stylepred_jax.train import create_train_state, make_optimizer, make_train_step


def _time(fn, *args, reps: int) -> float:
  out = fn(*args)
  jax.block_until_ready(out)
  t = time.perf_counter()
  for _ in range(reps):
    out = fn(*args)
  jax.block_until_ready(out)
  return (time.perf_counter() - t) / reps


def forward_flops(m, layout, batch: int) -> float:
  """Analytic matmul FLOPs of one model application (2 per multiply-add).

  XLA's cost analysis counts a `scan`/`while` body once, not once per trip,
  so it cannot be used for the rollout or the unrolled train step.
  """
  n, j = m.num_cond, len(layout.token_joints)
  d, q, h, hd = m.token_dim, m.qkv_dim, m.num_heads, m.qkv_dim // m.num_heads
  lh, lin, dout = m.lstm_hidden, len(layout.root_columns), layout.dim
  lat = m.num_components * m.latent_dim + m.num_components
  f = 2 * n * (lin + lh) * 4 * lh                             # two LSTMs, N frames in all
  f += 2 * 2 * lh * m.temporal_dim                            # F_t
  f += 2 * n * j * (3 * d + 3 * d * q + q * d)                # tokens, QKV, W^O
  f += 2 * 2 * n * h * j * j * hd                             # scores and weighted sum
  f += 2 * n * j * d * lat                                    # GMM parameters
  p1, p2 = m.pred_hidden
  r1, r2 = m.recon_hidden
  f += 2 * ((m.latent_dim + m.temporal_dim) * p1 + p1 * p2 + p2 * dout)
  f += 2 * (m.latent_dim * r1 + r1 * r2 + r2 * dout)
  return float(batch * f)


def _temp_mb(jitted, *args) -> float:
  ma = jitted.lower(*args).compile().memory_analysis()
  return getattr(ma, "temp_size_in_bytes", float("nan")) / 2**20


def matmul_rate(m: int, k: int, n: int, reps: int = 20) -> float:
  a = jax.random.normal(jax.random.PRNGKey(0), (m, k))
  b = jax.random.normal(jax.random.PRNGKey(1), (k, n))
  f = jax.jit(jnp.dot)
  return 2.0 * m * k * n / _time(f, a, b, reps=reps) / 1e9


def main():
  ap = argparse.ArgumentParser()
  ap.add_argument("--steps", type=int, default=20)
  ap.add_argument("--lstm_hidden", type=int, default=1024)
  ap.add_argument("--unroll", type=int, default=10)
  ap.add_argument("--train_batch", type=int, default=32)
  ap.add_argument("--rollout_batch", type=int, default=256)
  ap.add_argument("--horizon", type=int, default=25)
  args = ap.parse_args()

  cfg = get_base_config()
  cfg.model.lstm_hidden = args.lstm_hidden
  cfg.train.unroll = args.unroll
  layout = paper_layout([f"j{i}" for i in range(25)])
  model = build_model(cfg.model, layout)
  n, k = model.num_cond, args.unroll
  tx = make_optimizer(cfg.train, 1000)
  state = create_train_state(model, jax.random.PRNGKey(0), jnp.zeros((1, n, layout.dim)), tx)
  nparams = sum(x.size for x in jax.tree_util.tree_leaves(state.params))
  step = make_train_step(model, cfg.train, 1000)
  rng = jax.random.PRNGKey(0)
  batch = {"frames": jax.random.normal(rng, (args.train_batch, n + k, layout.dim))}

  # Forward + backward ~ 3x the forward matmuls, for each of the K unrolled steps.
  train_flops = 3 * k * forward_flops(model, layout, args.train_batch)
  train_mem = _temp_mb(step, state, batch, rng)
  state, m = step(state, batch, rng)
  jax.block_until_ready(m)
  t = time.perf_counter()
  for _ in range(args.steps):
    state, m = step(state, batch, rng)
  jax.block_until_ready(m)
  dt_train = (time.perf_counter() - t) / args.steps

  predict = make_predict_fn(model)
  seeds = jax.random.normal(rng, (args.rollout_batch, n, layout.dim))
  roll = lambda p, s: predict(p, s, args.horizon)
  roll_jit = jax.jit(roll)
  roll_flops = args.horizon * forward_flops(model, layout, args.rollout_batch)
  roll_mem = _temp_mb(roll_jit, state.params, seeds)
  dt_roll = _time(roll_jit, state.params, seeds, reps=max(3, args.steps // 4))

  in_dim = 6
  mm_train = matmul_rate(args.train_batch, args.lstm_hidden + in_dim, 4 * args.lstm_hidden)
  mm_roll = matmul_rate(args.rollout_batch, args.lstm_hidden + in_dim, 4 * args.lstm_hidden)
  mm_big = matmul_rate(1024, 1024, 1024)
  rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024

  print(f"device: {jax.devices()[0].device_kind} x{jax.device_count()}  jax {jax.__version__}")
  print(f"model: paper size, lstm_hidden={args.lstm_hidden}, {nparams/1e6:.2f} M params, "
        f"frame 81-D (25 joints), N={n}")
  print(f"train  : batch {args.train_batch}, K={k}: {1/dt_train:.2f} steps/s "
        f"({dt_train*1e3:.1f} ms/step), {train_flops/1e9:.2f} GFLOP/step -> "
        f"{train_flops/dt_train/1e9:.1f} GFLOP/s; compiled temp {train_mem:.0f} MiB")
  print(f"rollout: batch {args.rollout_batch} x {args.horizon} steps: "
        f"{args.rollout_batch*args.horizon/dt_roll:.0f} sequence-steps/s "
        f"({dt_roll*1e3:.1f} ms), {roll_flops/1e9:.2f} GFLOP -> "
        f"{roll_flops/dt_roll/1e9:.1f} GFLOP/s; compiled temp {roll_mem:.0f} MiB")
  print(f"matmul : {mm_train:.1f} GFLOP/s at {args.train_batch}x{args.lstm_hidden+in_dim}x"
        f"{4*args.lstm_hidden}, {mm_roll:.1f} at {args.rollout_batch}x{args.lstm_hidden+in_dim}x"
        f"{4*args.lstm_hidden}, {mm_big:.1f} at 1024^3")
  print(f"peak RSS: {rss:.0f} MiB")


if __name__ == "__main__":
  main()
