"""siMLPe (Guo et al., "Back to MLP: a simple baseline for human motion prediction", WACV 2023).

A position-space baseline of the 3D protocol (docs/baselines.md "siMLPe"). Input:
the last N = 50 frames of the 22 moving joints' positions in metres, (B, 50, 66)
(the dataset's `positions`). Forward pass, as the authors' H3.6M configuration:

  c = DCT x                               orthonormal DCT-II over the 50 frames
  f = fc_in(c)                            66 -> 66 on every frame
  g = blocks(f)                           48 x [g + LN_spatial(FC_temporal(g))], FC 50 -> 50
  y = IDCT fc_out(g)[:chunk] + x[-1]      66 -> 66, first `chunk` frames, residual to the last

The released checkpoint (commit c92c537) was trained without a residual around the
48 blocks; the authors' later code adds one (`g = f + blocks(f)`, `outer_residual=True`).
Measured: with the release, no outer residual gives the authors' numbers to 0.05 mm
and the outer residual is 4.8 mm worse at 80 ms. No nonlinearity anywhere; LN_spatial normalises over the 66 channels (eps 1e-5)
with per-channel alpha / beta. It predicts `chunk` = 10 frames per call; the
rollout (`rollout.rollout_chunks`) slides the window by 10 until the horizon.

`load_released(path)` reads the authors' released checkpoint, converted to
`.npz` with its PyTorch state-dict names and shapes (MIT licence, (c) 2022 Yuming
Du; docs/baselines.md repeats the notice).
"""
from __future__ import annotations

import os
import re

import chex
import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np

from stylepred_jax.configs.base import model_defaults
from stylepred_jax.errors import ConfigError
from stylepred_jax.models.registry import from_block, register_model

_D = model_defaults().simlpe   # every default is the config's (configs/base.py)


def dct_matrix(n: int) -> np.ndarray:
  """Orthonormal DCT-II matrix: D[k, i] = w_k cos(pi (i + 1/2) k / n); its inverse is D^T."""
  k = np.arange(n)[:, None]
  i = np.arange(n)[None, :]
  w = np.where(k == 0, np.sqrt(1.0 / n), np.sqrt(2.0 / n))
  return (w * np.cos(np.pi * (i + 0.5) * k / n)).astype(np.float64)


def _torch_linear_init(fan_in: int):
  """PyTorch's default nn.Linear init: U(-1/sqrt(fan_in), 1/sqrt(fan_in)), weight and bias."""
  bound = 1.0 / np.sqrt(fan_in)

  def init(key, shape, dtype=jnp.float32):
    return jax.random.uniform(key, shape, dtype, -bound, bound)
  return init


_TINY = nn.initializers.variance_scaling(1e-16, "fan_avg", "uniform")   # xavier_uniform, gain 1e-8


class Block(nn.Module):
  """g + LN_spatial(FC_temporal(g)) on (B, C, T) features."""
  seq_len: int
  channels: int

  @nn.compact
  def __call__(self, g):
    y = nn.Dense(self.seq_len, kernel_init=_TINY, bias_init=nn.initializers.zeros, name="fc")(g)
    mean = y.mean(axis=1, keepdims=True)
    var = jnp.square(y - mean).mean(axis=1, keepdims=True)
    y = (y - mean) / jnp.sqrt(var + 1e-5)
    alpha = self.param("alpha", nn.initializers.ones, (self.channels,))
    beta = self.param("beta", nn.initializers.zeros, (self.channels,))
    return g + y * alpha[None, :, None] + beta[None, :, None]


class SiMLPe(nn.Module):
  """`__call__(past (B, seq_len, dim), train) -> {"pred": (B, chunk, dim)}` in metres."""
  seq_len: int = _D.seq_len
  dim: int = _D.dim
  num_layers: int = _D.num_layers
  chunk: int = _D.chunk
  outer_residual: bool = _D.outer_residual
  space: str = "xyz"           # evaluation feeds joint positions, not normalised frames

  @property
  def num_cond(self) -> int:
    return self.seq_len

  @nn.compact
  def __call__(self, past, train: bool = False):
    chex.assert_shape(past, (None, self.seq_len, self.dim))
    d = jnp.asarray(dct_matrix(self.seq_len), past.dtype)
    c = jnp.einsum("kt,btc->bkc", d, past)
    f = nn.Dense(self.dim, kernel_init=_torch_linear_init(self.dim),
                 bias_init=_torch_linear_init(self.dim), name="motion_fc_in")(c)
    g = jnp.swapaxes(f, 1, 2)                                  # (B, C, T)
    h = g
    for i in range(self.num_layers):
      h = Block(self.seq_len, self.dim, name=f"block_{i}")(h)
    g = jnp.swapaxes(g + h if self.outer_residual else h, 1, 2)   # (B, T, C)
    y = nn.Dense(self.dim, kernel_init=_TINY, bias_init=nn.initializers.zeros,
                 name="motion_fc_out")(g)
    y = jnp.einsum("kt,bkc->btc", d, y)[:, :self.chunk]        # inverse DCT = D^T
    return {"pred": y + past[:, -1:]}


@register_model("simlpe", loss="joint_position")
def build(cfg, layout) -> SiMLPe:
  """config.model.simlpe (its `weights` key is read by the loader, not the module)."""
  return from_block(SiMLPe, cfg.simlpe, "model.simlpe")


_BLOCK = re.compile(r"^(?:motion_transformer\.transformer|motion_mlp\.mlps)\.(\d+)\.(fc0\.fc\.weight|"
                    r"fc0\.fc\.bias|norm0\.alpha|norm0\.beta)$")


def params_from_state_dict(arrays: dict[str, np.ndarray], model: SiMLPe, source: str = "weights") -> dict:
  """PyTorch state-dict arrays (Linear weight (out, in)) -> this module's params.

  Raises ConfigError naming every missing, extra or mis-shaped array.
  """
  expect: dict[str, tuple[tuple[int, ...], tuple[str, ...], bool]] = {}
  for name in ("motion_fc_in", "motion_fc_out"):
    expect[f"{name}.weight"] = ((model.dim, model.dim), (name, "kernel"), True)
    expect[f"{name}.bias"] = ((model.dim,), (name, "bias"), False)
  found: dict[tuple[str, ...], np.ndarray] = {}
  problems, seen = [], set()
  for key, arr in arrays.items():
    m = _BLOCK.match(key)
    if m:
      i, part = int(m.group(1)), m.group(2)
      canon = f"block.{i}.{part}"
      if i >= model.num_layers:
        problems.append(f"extra array {key!r} (the model has {model.num_layers} blocks)")
        continue
      shape, path, transpose = {
          "fc0.fc.weight": ((model.seq_len, model.seq_len), ("fc", "kernel"), True),
          "fc0.fc.bias": ((model.seq_len,), ("fc", "bias"), False),
          "norm0.alpha": ((1, model.dim, 1), ("alpha",), False),
          "norm0.beta": ((1, model.dim, 1), ("beta",), False)}[part]
      path = (f"block_{i}",) + path
    elif key in expect:
      canon = key
      shape, path, transpose = expect[key]
    else:
      problems.append(f"extra array {key!r}")
      continue
    if canon in seen:
      problems.append(f"array {key!r} given twice (old and new block names)")
      continue
    seen.add(canon)
    a = np.asarray(arr, np.float32)
    if a.shape != shape:
      problems.append(f"array {key!r} has shape {a.shape}, expected {shape}")
      continue
    found[path] = a.T if transpose else a.reshape(-1) if path[-1] in ("alpha", "beta") else a
  for key in expect:
    if key not in seen:
      problems.append(f"missing array {key!r}")
  for i in range(model.num_layers):
    for part in ("fc0.fc.weight", "fc0.fc.bias", "norm0.alpha", "norm0.beta"):
      if f"block.{i}.{part}" not in seen:
        problems.append(f"missing array 'motion_transformer.transformer.{i}.{part}'")
  if problems:
    more = f" (and {len(problems) - 8} more)" if len(problems) > 8 else ""
    raise ConfigError(f"{source}: not a siMLPe checkpoint for this config: "
                      + "; ".join(problems[:8]) + more)
  params: dict = {}
  for path, a in found.items():
    node = params
    for p in path[:-1]:
      node = node.setdefault(p, {})
    node[path[-1]] = jnp.asarray(a)
  return params


def state_dict_from_params(params) -> dict[str, np.ndarray]:
  """The inverse of `params_from_state_dict`, with the release's block names."""
  out = {}
  for name in ("motion_fc_in", "motion_fc_out"):
    out[f"{name}.weight"] = np.asarray(params[name]["kernel"]).T
    out[f"{name}.bias"] = np.asarray(params[name]["bias"])
  i = 0
  while f"block_{i}" in params:
    b, pre = params[f"block_{i}"], f"motion_transformer.transformer.{i}"
    out[f"{pre}.fc0.fc.weight"] = np.asarray(b["fc"]["kernel"]).T
    out[f"{pre}.fc0.fc.bias"] = np.asarray(b["fc"]["bias"])
    out[f"{pre}.norm0.alpha"] = np.asarray(b["alpha"]).reshape(1, -1, 1)
    out[f"{pre}.norm0.beta"] = np.asarray(b["beta"]).reshape(1, -1, 1)
    i += 1
  return out


def load_released(path: str, model: SiMLPe) -> dict:
  """Params from an `.npz` of the authors' state dict (`config.model.simlpe.weights`)."""
  if not os.path.isfile(path):
    raise ConfigError(f"config.model.simlpe.weights={path!r}: file not found")
  try:
    with np.load(path, allow_pickle=False) as z:
      arrays = {k: z[k] for k in z.files}
  except (ValueError, OSError) as e:
    raise ConfigError(f"config.model.simlpe.weights={path!r}: not a readable .npz ({e})") from None
  return params_from_state_dict(arrays, model, f"config.model.simlpe.weights={path!r}")
