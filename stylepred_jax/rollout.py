"""The one autoregressive rollout (docs/model.md "Rollout"): a `lax.scan` over the horizon.

Every model is driven through the same three calls on a *carry*:

  carry = init_carry(seed_frames)          # from the conditioning frames
  pred, carry, aux = step(carry)           # predict the next frame
  carry = feed(carry, frame)               # append the frame actually used next

The contract has two forms, `WindowModel` and `StatefulModel` below. For a
window model (zero/constant velocity) the carry is the last N frames and
`feed` slides the window. A stateful model defines the three methods itself:
the paper's model carries its window and the window's per-frame style
encodings (each frame is encoded once), the RNN baselines their recurrent
state.

The same function serves evaluation and sampling (feeding back the model's
own predictions) and the training unroll with scheduled sampling (Bengio et
al. 2015): at step k the fed frame is the ground truth where
`teacher_mask[:, k]` is true and the prediction otherwise.
"""
from __future__ import annotations

import functools
from typing import Any, Callable, Protocol, runtime_checkable

import chex
import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np

from stylepred_jax.models import deferred


@runtime_checkable
class WindowModel(Protocol):
  """`__call__(frames (B, N, D), train) -> {"pred": (B, D), ...}`; `num_cond` = N."""
  num_cond: int

  def __call__(self, frames, train: bool = False) -> dict: ...


@runtime_checkable
class StatefulModel(Protocol):
  """`stateful = True` and the three carry methods (applied with `method=`).

  `step` returns (pred (B, D), carry, aux): aux holds `last` (B, D), the frame
  the prediction is residual to, and for the paper's loss `recon` and `kl`.
  Optional: `peels_last_step` and `step(carry, train, last=True)`, a final step that
  skips work for later steps (its carry is not used again; `_scan_steps`); and
  `finishes_steps` with `finish(aux)`, which maps the steps' stacked aux (steps on
  axis 0) once after the scan, for outputs that nothing feeds back (the paper's
  reconstruction decoder, run over all steps' rows at once).
  """
  num_cond: int
  stateful: bool

  def init_carry(self, seed_frames) -> Any: ...
  def step(self, carry, train: bool = False) -> tuple[Any, Any, dict]: ...
  def feed(self, carry, frame) -> Any: ...


def _window_init(model, seed_frames):
  return seed_frames[:, -model.num_cond:]


def _window_feed(window, frame):
  return jnp.concatenate([window[:, 1:], frame[:, None].astype(window.dtype)], axis=1)


def _model_fns(model: nn.Module, variables, seed_frames, train: bool, init_probes=None):
  """(initial carry, step(carry, rng, probe) -> (pred, carry, aux), feed(carry, frame) -> carry,
  init_carry's deferred inputs or None): a `stateful` model's own methods, or a window model's
  sliding window. With a `probe` (`models/deferred.py`) the step's deferred products' inputs
  come back as aux["deferred"]; with `init_probes`, those of init_carry's own scan."""
  stateful = getattr(model, "stateful", False)

  def step(carry, r, probe=None, last=False):
    rngs = {"latent": r} if train else None
    if last:                          # a `peels_last_step` model's final step (`_scan_steps`)
      return model.apply(variables, carry, train=train, rngs=rngs, method="step", last=True)
    if probe is not None:
      (pred, carry, aux), st = model.apply(dict(variables, **{deferred.PROBES: probe}), carry,
                                           train=train, rngs=rngs, method="step",
                                           mutable=[deferred.INPUTS])
      return pred, carry, dict(aux, deferred=st[deferred.INPUTS])
    if stateful:
      return model.apply(variables, carry, train=train, rngs=rngs, method="step")
    out = model.apply(variables, carry, train=train, rngs=rngs)
    return out["pred"], carry, dict(out, last=carry[:, -1])

  def feed(carry, frame):
    if stateful:
      return model.apply(variables, carry, frame, method="feed")
    return _window_feed(carry, frame)

  init_inputs = None
  if not stateful:
    carry = _window_init(model, seed_frames)
  elif init_probes is not None:
    carry, st = model.apply(dict(variables, **{deferred.PROBES: init_probes}), seed_frames,
                            method="init_carry", mutable=[deferred.INPUTS])
    init_inputs = st[deferred.INPUTS]
  else:
    carry = model.apply(variables, seed_frames, method="init_carry")
  return carry, step, feed, init_inputs


def rollout(model: nn.Module, params, seed_frames: jnp.ndarray, horizon: int, *,
            train: bool = False, rng: jax.Array | None = None,
            teacher: jnp.ndarray | None = None, teacher_mask: jnp.ndarray | None = None,
            stop_feedback_grad: bool = False, probes: dict | None = None,
            unroll: int | bool = 1) -> tuple[jnp.ndarray, Any]:
  """Autoregressive rollout of `model` from `seed_frames`.

  Args:
    model: a Flax module (window model, or `stateful` with init_carry/step/feed).
    params: its parameters (`{}` for parameter-free baselines).
    seed_frames: (B, T0, D) conditioning frames, T0 >= model.num_cond.
    horizon: frames to predict (static).
    train: training mode (latent sampling); needs `rng`.
    rng: split once per step for the model's `latent` stream.
    teacher: (B, horizon, D) ground-truth continuation, for teacher forcing.
    teacher_mask: (B, horizon) bool, True where the ground truth is fed.
    stop_feedback_grad: no gradient through fed-back predictions.
    probes: zero probes (`deferral_probes`) for a model's deferred products, `{"step",
      "init"}` (the rollout's steps; init_carry's own scan); their cotangents and
      aux["deferred"] (the products' inputs by phase, stacked on axis 0 as the probes
      are) give the weights' gradients (`models/deferred.py`).
    unroll: `lax.scan`'s unroll (True: the whole horizon as straight-line code, which the
      paper-size training unroll runs faster; docs/performance.md). Same values, but the
      compiler may round differently.

  Returns:
    predictions (B, horizon, D) and the model's per-step `aux` stacked on axis 1.
  """
  chex.assert_rank(seed_frames, 3)
  if seed_frames.shape[1] < model.num_cond:
    raise ValueError(f"rollout needs {model.num_cond} seed frames, got {seed_frames.shape[1]}")
  b, _, d = seed_frames.shape
  probes = probes or {}
  carry, step, feed, init_inputs = _model_fns(model, {"params": params}, seed_frames, train,
                                              probes.get("init"))
  rng = jax.random.PRNGKey(0) if rng is None else rng
  xs = {"rng": jax.random.split(rng, horizon)}
  if "step" in probes:
    xs["probe"] = probes["step"]
  if teacher is not None:
    chex.assert_shape(teacher, (b, horizon, d))
    chex.assert_shape(teacher_mask, (b, horizon))
    xs["teacher"] = jnp.swapaxes(teacher, 0, 1)
    xs["mask"] = jnp.swapaxes(teacher_mask, 0, 1)

  def body(carry, x):
    pred, carry, aux = step(carry, x["rng"], x.get("probe"))
    frame = jax.lax.stop_gradient(pred) if stop_feedback_grad else pred
    if teacher is not None:
      frame = jnp.where(x["mask"][:, None], x["teacher"], frame)
    return feed(carry, frame), (pred, aux)

  preds, aux = _scan_steps(model, body, step, carry, xs, unroll)
  if getattr(model, "finishes_steps", False):
    aux = model.apply({"params": params}, aux, method="finish")
  inputs = {k: v for k, v in (("step", aux.pop("deferred", None)), ("init", init_inputs)) if v}
  swap = lambda a: jnp.swapaxes(a, 0, 1) if a.ndim >= 2 else a
  aux = dict(jax.tree_util.tree_map(swap, aux), **({"deferred": inputs} if inputs else {}))
  return jnp.swapaxes(preds, 0, 1), aux


def _scan_steps(model, body, step, carry, xs, unroll):
  """`lax.scan(body)` over the steps, stacked (pred, aux). For a model whose last step can
  skip work (`peels_last_step`: the LSTM pipeline's later windows; no feed after it) that
  step runs after the scan as `step(..., last=True)`, except when the deferred products
  need every step's inputs alike (`probe`)."""
  if not getattr(model, "peels_last_step", False) or "probe" in xs or not len(xs["rng"]):
    return jax.lax.scan(body, carry, xs, unroll=unroll)[1]
  head, tail = (jax.tree_util.tree_map(f, xs) for f in (lambda a: a[:-1], lambda a: a[-1]))
  carry, (preds, aux) = jax.lax.scan(body, carry, head, unroll=unroll)
  pred, _, last = step(carry, tail["rng"], last=True)
  cat = lambda a, b: jnp.concatenate([a, b[None].astype(a.dtype)])
  return cat(preds, pred), jax.tree_util.tree_map(cat, aux, last)


def deferral_probes(model: nn.Module, params, seed_frames: jnp.ndarray, horizon: int) -> dict | None:
  """Zero probes for a training `rollout` of `model` whose weight gradients are deferred
  (`model.defers_weight_grads`): `{"step": ...}` for the products its `step` marks, stacked
  for `horizon` steps, and `{"init": ...}` for those its `init_carry` runs in its own scan
  (`deferred.scan`); None when it defers none."""
  if not getattr(model, "defers_weight_grads", False):
    return None
  variables = {"params": params}

  def init_carry(mutable):
    return model.apply(variables, seed_frames, method="init_carry", mutable=mutable)

  def one_step(mutable):                     # traced for shapes only (`probes_like`)
    carry = model.apply(variables, seed_frames, method="init_carry")
    return model.apply(variables, carry, train=True, rngs={"latent": jax.random.PRNGKey(0)},
                       method="step", mutable=mutable)
  out = {"step": deferred.probes_like(one_step, horizon),
         "init": deferred.probes_like(init_carry, None)}
  return {k: v for k, v in out.items() if v} or None


def rollout_chunks(model: nn.Module, params, seed_frames: jnp.ndarray, horizon: int) -> jnp.ndarray:
  """The rollout of a *chunk* model (`chunk` frames per call, e.g. siMLPe): a `lax.scan`
  over ceil(horizon / chunk) calls, each window slid by `chunk` onto the predictions,
  as Guo et al.'s test does. Returns (B, horizon, D)."""
  chex.assert_rank(seed_frames, 3)
  n, k = model.num_cond, int(model.chunk)
  if seed_frames.shape[1] < n:
    raise ValueError(f"rollout needs {n} seed frames, got {seed_frames.shape[1]}")
  calls = -(-horizon // k)

  def body(window, _):
    pred = model.apply({"params": params}, window)["pred"]
    return jnp.concatenate([window[:, k:], pred], axis=1)[:, -n:], pred

  _, preds = jax.lax.scan(body, seed_frames[:, -n:], None, length=calls)
  preds = jnp.swapaxes(preds, 0, 1).reshape(seed_frames.shape[0], calls * k, -1)
  return preds[:, :horizon]


def make_predict_fn(model: nn.Module, mesh=None) -> Callable:
  """Jitted `predict(params, seed_frames, horizon) -> (B, horizon, D)` (deterministic).

  With a `mesh` the batch is padded to a multiple of the device count and
  sharded over the "data" axis; params are replicated.
  """

  @functools.partial(jax.jit, static_argnames=("horizon",))
  def predict(params, seed_frames, horizon: int):
    if getattr(model, "chunk", 0):
      return rollout_chunks(model, params, seed_frames, horizon)
    preds, _ = rollout(model, params, seed_frames, horizon)
    return preds
  if mesh is None or mesh.devices.size == 1:
    return predict
  from stylepred_jax.parallel import batch_sharded, replicated
  n = mesh.devices.size

  def sharded(params, seed_frames, horizon: int):
    b = seed_frames.shape[0]
    pad = (-b) % n
    if pad:
      seed_frames = jnp.concatenate([seed_frames, jnp.repeat(seed_frames[-1:], pad, 0)], 0)
    seeds = (jax.device_put(seed_frames, batch_sharded(mesh)) if jax.process_count() == 1 else
             jax.make_array_from_process_local_data(batch_sharded(mesh), np.asarray(seed_frames),
                                                    (seed_frames.shape[0],) + seed_frames.shape[1:]))
    out = predict(jax.device_put(params, replicated(mesh)), seeds, horizon)
    if jax.process_count() > 1:                 # every process gets the whole prediction
      out = jax.jit(lambda x: x, out_shardings=replicated(mesh))(out).addressable_data(0)
    return out[:b]
  return sharded
