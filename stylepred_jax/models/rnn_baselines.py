"""Stateful RNN baselines under the shared rollout contract (docs/baselines.md).

Both carry their recurrent state through `init_carry / step / feed`
(`stylepred_jax.rollout`), so evaluation, sampling and training unroll them
with the same `lax.scan` as the paper's model. Cells are written out on
explicit parameters so the encoder scan and the decoder steps share weights
(Martinez's tied seq2seq; TP-RNN's shared level-1 LSTM).
"""
from __future__ import annotations

import chex
import flax.linen as nn
import jax
import jax.numpy as jnp

from stylepred_jax.configs.base import model_defaults
from stylepred_jax.layout import FrameLayout
from stylepred_jax.models import deferred, kernels
from stylepred_jax.models.registry import from_block, register_model

_D = model_defaults()   # every default is the config's (configs/base.py)

# From this width on, a training unroll forms each recurrent kernel's dW as one product over
# all its time steps, seed encoder and rollout together (`models/deferred.py`), instead of one
# product and one pass over the kernel's accumulator per step. Equal up to rounding; below it
# (the CPU-sized runs) the gradients keep their bits (docs/performance.md).
DEFER_MIN_HIDDEN = 512


def _product_fn(module: nn.Module):
  """The recurrent products' form: with the deferral (from `DEFER_MIN_HIDDEN`) forward and
  dx as transposed problems (`kernels.matmul_t`: 16-row products run 1.3-3x faster so),
  below it the plain product, so the CPU-sized runs keep their bits (docs/performance.md)."""
  return kernels.matmul_t if module.defers_weight_grads else jnp.matmul


def _step_dot(module: nn.Module):
  """The step's `dot(name, x, w)`: a `deferred.product` (x @ w unless deferred)."""
  return lambda name, x, w: deferred.product(module, name, x, w, _product_fn(module))

_glorot = nn.initializers.glorot_uniform()


def _uniform(scale: float):
  def init(key, shape, dtype=jnp.float32):
    return jax.random.uniform(key, shape, dtype, -scale, scale)
  return init


class Seq2Seq(nn.Module):
  """Martinez et al. 2017 residual seq2seq: one tied GRU(1024), residual output.

  "Residual sup." when the frames carry the raw 0/1 action one-hot
  (`config.data.label_one_hot`, method `seq2seq_sup`), "residual unsup."
  without it (`seq2seq_unsup`). Kept from the released code (docs/baselines.md): the TF1 GRU form (reset gate
  on h before the matmul, gate bias 1.0, Glorot kernels), the U(-0.04, 0.04)
  output layer, the residual `y_{t+1} = y_t + W h_t + b`, the encoder over the
  first `num_cond - 1` frames with the last conditioning frame as the first
  decoder input, and sampling-based training (own predictions fed back, with
  gradient).
  """
  layout: FrameLayout
  num_cond: int = _D.num_cond
  hidden: int = _D.seq2seq.hidden
  stateful: bool = True

  def setup(self):
    d, h = self.layout.dim, self.hidden
    self.wg = self.param("gates_kernel", _glorot, (d + h, 2 * h))
    self.bg = self.param("gates_bias", nn.initializers.ones, (2 * h,))
    self.wc = self.param("candidate_kernel", _glorot, (d + h, h))
    self.bc = self.param("candidate_bias", nn.initializers.zeros, (h,))
    self.wo = self.param("out_kernel", _uniform(0.04), (h, d))
    self.bo = self.param("out_bias", _uniform(0.04), (d,))

  @property
  def defers_weight_grads(self) -> bool:
    return self.hidden >= DEFER_MIN_HIDDEN

  def deferred_param_grads(self, dw: dict) -> dict:
    """`deferred.weight_grads`'s products, placed in the parameter tree."""
    return {"gates_kernel": dw["gates"], "candidate_kernel": dw["candidate"]}

  def _gru(self, x, h, dot=deferred.matmul):
    g = jax.nn.sigmoid(dot("gates", jnp.concatenate([x, h], -1), self.wg) + self.bg)
    r, u = jnp.split(g, 2, axis=-1)
    c = jnp.tanh(dot("candidate", jnp.concatenate([x, r * h], -1), self.wc) + self.bc)
    return u * h + (1.0 - u) * c

  def init_carry(self, seed):
    chex.assert_rank(seed, 3)
    b, hid = seed.shape[0], self.hidden
    enc = jnp.swapaxes(seed[:, -self.num_cond:-1], 0, 1)
    t = enc.shape[0]
    h = deferred.scan(self, lambda h, x, dot: self._gru(x, h, dot), jnp.zeros((b, hid), seed.dtype),
                      enc, {"gates": (t, b, 2 * hid), "candidate": (t, b, hid)}, _product_fn(self))
    return {"h": h, "x": seed[:, -1]}

  def step(self, carry, train: bool = False):
    h = self._gru(carry["x"], carry["h"], _step_dot(self))
    pred = carry["x"] + h @ self.wo + self.bo
    return pred, {"h": h, "x": carry["x"]}, {"last": carry["x"]}

  def feed(self, carry, frame):
    return {"h": carry["h"], "x": frame}

  def __call__(self, seed, train: bool = False):
    """One prediction from a seed (for init and shape checks)."""
    return {"pred": self.step(self.init_carry(seed), train)[0]}


class TPRNN(nn.Module):
  """TP-RNN basic model (Chiu et al. 2019): M = 2 levels, K = 2 phases, on velocities.

  Kept from the released code (docs/baselines.md): velocity input u_t = x_t -
  x_{t-1} (u_0 = 0); TF1 BasicLSTMCell gates (i, j, f, o) with forget bias +1
  and zero bias init; level 1 has one LSTM weight set and two phase states,
  updating phase (t - 1) mod 2 at step t from level 0's same-step output; the
  MLP head 256 -> 128 -> D with LeakyReLU(0.3) reads [u_t, h0_{t-1}, h1_{t-1}]
  (the *one-step-stale* LSTM outputs, which produced the published numbers);
  residual x_{t+1} = x_t + MLP; always autoregressive, gradients through the
  fed-back predictions. Not kept: test-set checkpoint selection, the unused
  activity head.
  """
  layout: FrameLayout
  num_cond: int = _D.num_cond
  hidden: int = _D.tprnn.hidden
  alpha: float = _D.tprnn.alpha
  stateful: bool = True

  def setup(self):
    d, h = self.layout.dim, self.hidden
    self.w0 = self.param("lstm0_kernel", _glorot, (d + h, 4 * h))
    self.b0 = self.param("lstm0_bias", nn.initializers.zeros, (4 * h,))
    self.w1 = self.param("lstm1_kernel", _glorot, (2 * h, 4 * h))
    self.b1 = self.param("lstm1_bias", nn.initializers.zeros, (4 * h,))
    self.mlp = [nn.Dense(256, kernel_init=_glorot), nn.Dense(128, kernel_init=_glorot),
                nn.Dense(d, kernel_init=_glorot)]

  @property
  def defers_weight_grads(self) -> bool:
    return self.hidden >= DEFER_MIN_HIDDEN

  def deferred_param_grads(self, dw: dict) -> dict:
    """`deferred.weight_grads`'s products, placed in the parameter tree."""
    return {"lstm0_kernel": dw["lstm0"], "lstm1_kernel": dw["lstm1"]}

  @staticmethod
  def _lstm(z, state):
    """TF1 BasicLSTMCell from its gate pre-activations z = [x, h] W + b."""
    c, _ = state
    i, j, f, o = jnp.split(z, 4, axis=-1)
    c = c * jax.nn.sigmoid(f + 1.0) + jax.nn.sigmoid(i) * jnp.tanh(j)
    return c, jnp.tanh(c) * jax.nn.sigmoid(o)

  def _update(self, s, u, dot=deferred.matmul):
    """One time step of the recurrent stack consuming velocity u at step s["t"]; `dot(name,
    x, w)` forms its two products (`deferred.scan` / `_step_dot`)."""
    s0 = self._lstm(dot("lstm0", jnp.concatenate([u, s["l0"][1]], -1), self.w0) + self.b0, s["l0"])
    phase = (s["t"] - 1) % 2
    sel = jax.tree_util.tree_map(lambda a, b: jnp.where(phase == 0, a, b), s["l1p0"], s["l1p1"])
    new = self._lstm(dot("lstm1", jnp.concatenate([s0[1], sel[1]], -1), self.w1) + self.b1, sel)
    p0 = jax.tree_util.tree_map(lambda n, o: jnp.where(phase == 0, n, o), new, s["l1p0"])
    p1 = jax.tree_util.tree_map(lambda n, o: jnp.where(phase == 1, n, o), new, s["l1p1"])
    return dict(s, l0=s0, l1p0=p0, l1p1=p1, h0=s0[1], h1=new[1], t=s["t"] + 1)

  def _head(self, u, h0, h1):
    z = jnp.concatenate([u, h0, h1], -1)
    for k, layer in enumerate(self.mlp):
      z = layer(z)
      if k < 2:
        z = nn.leaky_relu(z, self.alpha)
    return z

  def init_carry(self, seed):
    chex.assert_rank(seed, 3)
    seed = seed[:, -self.num_cond:]
    b, h = seed.shape[0], self.hidden
    z = jnp.zeros((b, h), seed.dtype)
    s = {"l0": (z, z), "l1p0": (z, z), "l1p1": (z, z), "h0": z, "h1": z,
         "t": jnp.zeros((), jnp.int32)}
    vel = jnp.concatenate([jnp.zeros_like(seed[:, :1]), seed[:, 1:] - seed[:, :-1]], 1)
    # Steps t = 0 .. num_cond - 2 consume ground-truth velocities (no prediction).
    t = self.num_cond - 1
    s = deferred.scan(self, self._update, s, jnp.swapaxes(vel[:, :-1], 0, 1),
                      {"lstm0": (t, b, 4 * h), "lstm1": (t, b, 4 * h)}, _product_fn(self))
    return dict(s, x=seed[:, -1], u=vel[:, -1])

  def step(self, carry, train: bool = False):
    pred = carry["x"] + self._head(carry["u"], carry["h0"], carry["h1"])
    return pred, self._update(carry, carry["u"], _step_dot(self)), {"last": carry["x"]}

  def feed(self, carry, frame):
    return dict(carry, u=frame - carry["x"], x=frame)

  def __call__(self, seed, train: bool = False):
    return {"pred": self.step(self.init_carry(seed), train)[0]}


@register_model("seq2seq", loss="mse")
def build_seq2seq(cfg, layout) -> nn.Module:
  """config.model.seq2seq.hidden; N = config.model.num_cond (the protocol's past)."""
  return from_block(Seq2Seq, cfg.seq2seq, "model.seq2seq", layout=layout, num_cond=int(cfg.num_cond))


@register_model("tprnn", loss="mse")
def build_tprnn(cfg, layout) -> nn.Module:
  """config.model.tprnn.{hidden, alpha}."""
  return from_block(TPRNN, cfg.tprnn, "model.tprnn", layout=layout, num_cond=int(cfg.num_cond))
