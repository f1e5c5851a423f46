"""The one autoregressive rollout (SPEC s.2 "Rollout"): a `lax.scan` over the horizon.

Predict c_{N+1} from the window, slide the window, repeat. The same function
serves evaluation and sampling (feedback of the model's own predictions) and
the training unroll with scheduled sampling (Bengio et al. 2015): at step k
the frame fed back is the ground truth where `teacher_mask[k]` is true and the
prediction otherwise.
"""
from __future__ import annotations

import functools
from typing import Any, Callable

import chex
import flax.linen as nn
import jax
import jax.numpy as jnp

StepFn = Callable[[jnp.ndarray, jax.Array], tuple[jnp.ndarray, Any]]


def rollout(step_fn: StepFn, seed_frames: jnp.ndarray, horizon: int, *, num_cond: int,
            rng: jax.Array | None = None, teacher: jnp.ndarray | None = None,
            teacher_mask: jnp.ndarray | None = None, stop_feedback_grad: bool = False,
            ) -> tuple[jnp.ndarray, Any]:
  """Autoregressive rollout.

  Args:
    step_fn: `(window (B, num_cond, D), rng) -> (next frame (B, D), aux)`.
    seed_frames: (B, T0, D) conditioning frames, T0 >= num_cond; the last
      `num_cond` are the first window.
    horizon: number of frames to predict (static).
    num_cond: window length N.
    rng: split once per step and handed to `step_fn` (None: a fixed key).
    teacher: (B, horizon, D) ground-truth continuation, for teacher forcing.
    teacher_mask: (B, horizon) bool, True where the ground truth is fed back.
    stop_feedback_grad: no gradient through fed-back predictions.

  Returns:
    predictions (B, horizon, D) and the per-step `aux` stacked on axis 1.
  """
  chex.assert_rank(seed_frames, 3)
  if seed_frames.shape[1] < num_cond:
    raise ValueError(f"rollout needs {num_cond} seed frames, got {seed_frames.shape[1]}")
  b, _, d = seed_frames.shape
  window = seed_frames[:, -num_cond:]
  rng = jax.random.PRNGKey(0) if rng is None else rng
  xs = {"rng": jax.random.split(rng, horizon)}
  if teacher is not None:
    chex.assert_shape(teacher, (b, horizon, d))
    chex.assert_shape(teacher_mask, (b, horizon))
    xs["teacher"] = jnp.swapaxes(teacher, 0, 1)
    xs["mask"] = jnp.swapaxes(teacher_mask, 0, 1)

  def body(win, x):
    nxt, aux = step_fn(win, x["rng"])
    feed = jax.lax.stop_gradient(nxt) if stop_feedback_grad else nxt
    if teacher is not None:
      feed = jnp.where(x["mask"][:, None], x["teacher"], feed)
    win = jnp.concatenate([win[:, 1:], feed[:, None].astype(win.dtype)], axis=1)
    return win, (nxt, aux)

  _, (preds, aux) = jax.lax.scan(body, window, xs)
  swap = lambda a: jnp.swapaxes(a, 0, 1) if a.ndim >= 2 else a
  return jnp.swapaxes(preds, 0, 1), jax.tree_util.tree_map(swap, aux)


def model_step_fn(model: nn.Module, params, train: bool = False) -> StepFn:
  """`step_fn` of a Flax model: deterministic unless `train` (latent sampling)."""
  variables = {"params": params}

  def step(window, rng):
    out = model.apply(variables, window, train=train, rngs={"latent": rng} if train else None)
    return out["pred"], out
  return step


def make_predict_fn(model: nn.Module) -> Callable:
  """Jitted `predict(params, seed_frames, horizon) -> (B, horizon, D)` for evaluation."""

  @functools.partial(jax.jit, static_argnames=("horizon",))
  def predict(params, seed_frames, horizon: int):
    preds, _ = rollout(model_step_fn(model, params), seed_frames, horizon,
                       num_cond=model.num_cond)
    return preds
  return predict
