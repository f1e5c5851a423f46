"""Optimiser, train state and the jitted train step (paper sec. 4.2.3, SPEC s.2 "Training")."""
from __future__ import annotations

from typing import Any, Callable

import flax.linen as nn
import jax
import jax.numpy as jnp
import optax
from flax.training import train_state

from stylepred_jax.losses import motion_loss, mse_loss
from stylepred_jax.rollout import rollout


def learning_rate_schedule(tcfg, steps_per_epoch: int) -> optax.Schedule:
  """lr * decay^epoch (paper: 0.005, x0.98 per epoch), staircase per epoch."""
  return optax.exponential_decay(tcfg.learning_rate, transition_steps=steps_per_epoch,
                                 decay_rate=tcfg.lr_decay_per_epoch, staircase=True)


def make_optimizer(tcfg, steps_per_epoch: int) -> optax.GradientTransformation:
  """Adam with the per-epoch decay; optional global-norm clipping (not in the paper)."""
  parts = []
  if tcfg.grad_clip and tcfg.grad_clip > 0:
    parts.append(optax.clip_by_global_norm(tcfg.grad_clip))
  lr = learning_rate_schedule(tcfg, steps_per_epoch)
  name = tcfg.get("optimizer", "adam")
  if name == "adam":
    parts.append(optax.adam(lr))
  elif name == "sgd":
    parts.append(optax.sgd(lr))
  else:
    raise ValueError(f"config.train.optimizer={name!r}; expected 'adam' or 'sgd'")
  return optax.chain(*parts)


def teacher_probability(step, tcfg, steps_per_epoch: int):
  """Scheduled sampling P(epoch) = clip(start - decay * epoch, floor, 1) (Bengio et al. 2015).

  The paper: start 1, decay 0.025. Sampling-based baselines (Martinez,
  TP-RNN) always feed their own predictions: start 0.
  """
  epoch = step // steps_per_epoch
  start = tcfg.get("teacher_start", 1.0)
  return jnp.clip(start - tcfg.teacher_decay_per_epoch * epoch, tcfg.teacher_floor, 1.0)


def create_train_state(model: nn.Module, rng: jax.Array, example_frames: jnp.ndarray,
                       tx: optax.GradientTransformation) -> train_state.TrainState:
  params = model.init({"params": rng, "latent": rng}, example_frames, train=False)["params"]
  state = train_state.TrainState.create(apply_fn=model.apply, params=params, tx=tx)
  # A concrete int32 step (not a weakly-typed Python int), so that the state
  # returned by the first train_step has the same type and nothing retraces.
  return state.replace(step=jnp.asarray(0, jnp.int32))


def make_train_step(model: nn.Module, tcfg, steps_per_epoch: int) -> Callable:
  """`train_step(state, batch, rng) -> (state, metrics)`, jitted, state donated.

  The K-step scheduled-sampling unroll is the shared `rollout` scan; `rng` is
  the run's base key, folded with the step so a resumed run draws the same
  numbers as an uninterrupted one.
  """
  n = model.num_cond
  weights = {k: float(tcfg.loss_weights[k]) for k in ("kl", "pre", "recon", "smooth")}
  loss_kind = getattr(model, "loss", "paper")
  schedule = learning_rate_schedule(tcfg, steps_per_epoch)

  def train_step(state: train_state.TrainState, batch: dict[str, Any], rng: jax.Array):
    frames = batch["frames"]
    b, length, _ = frames.shape
    k = length - n
    rng = jax.random.fold_in(rng, state.step)
    mask_rng, model_rng = jax.random.split(rng)
    p_teacher = teacher_probability(state.step, tcfg, steps_per_epoch)
    mask = jax.random.bernoulli(mask_rng, p_teacher, (b, k))

    def loss_fn(params):
      preds, out = rollout(model, params, frames[:, :n], k, train=True, rng=model_rng,
                           teacher=frames[:, n:], teacher_mask=mask,
                           stop_feedback_grad=not tcfg.backprop_through_feedback)
      if loss_kind == "mse":
        return mse_loss(preds, frames[:, n:])
      return motion_loss(dict(out, pred=preds), frames, n, weights)

    (loss, terms), grads = jax.value_and_grad(loss_fn, has_aux=True)(state.params)
    new_state = state.apply_gradients(grads=grads)
    metrics = dict(terms, loss=loss, grad_norm=optax.tree.norm(grads),
                   param_norm=optax.tree.norm(new_state.params),
                   learning_rate=schedule(state.step), p_teacher=p_teacher)
    return new_state, metrics

  return jax.jit(train_step, donate_argnums=(0,))
