r"""The paper's model (Zhong, Hu & Xia 2022, sec. 4; docs/model.md) in Flax Linen.

  frames c_1..c_N --> StyleEncoder (sec. 4.2.1, eq. 4-7) --> latent (eq. 8) --> F_s
                  \-> TemporalEncoder (sec. 4.2.2, two LSTMs) ------------> F_t
  [F_s, F_t] --> prediction decoder --> delta;   c_{N+1} = c_N + delta
  F_s        --> reconstruction decoder --> c~_N (training signal only)

Choices where the paper is silent (docs/model.md):
  * Attention width: Q = K = V = 32 is the *total* width (8 heads x 4),
    projected once from the token (flax `MultiHeadDotProductAttention`; eq. 4-5
    compose two linear maps, which is one linear map). Scaling is
    1/sqrt(head width), the standard transformer choice, not 1/sqrt(D).
  * Tokens: one per joint, its exp-map (3 values, dropped components zero)
    through a shared Dense(32) plus a learned joint embedding.
  * Activations: ReLU in the hidden layers of both decoders and the FC encoder.
  * The prediction decoder's last layer starts at 1e-2 of the default scale,
    so an untrained model starts near zero-velocity (residual, Martinez 2017).
"""
from __future__ import annotations

from typing import Sequence

import chex
import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np

from stylepred_jax.configs.base import stylepred_defaults
from stylepred_jax.layout import FrameLayout
from stylepred_jax.models import deferred
from stylepred_jax.models import kernels as kern
from stylepred_jax.models.registry import choice, from_block, register_model

# Every default is the config's (configs/base.py); the modules only read it.
_D = stylepred_defaults()


class MLP(nn.Module):
  """Dense layers with ReLU between them (none after the last)."""
  features: Sequence[int]
  last_init_scale: float = 1.0

  @nn.compact
  def __call__(self, x):
    for i, f in enumerate(self.features):
      last = i == len(self.features) - 1
      init = (nn.initializers.variance_scaling(self.last_init_scale**2, "fan_in", "truncated_normal")
              if last else nn.initializers.lecun_normal())
      x = nn.Dense(f, kernel_init=init)(x)
      if not last:
        x = nn.relu(x)
    return x


def joint_tokens(frames: jnp.ndarray, layout: FrameLayout) -> jnp.ndarray:
  """(..., D) frames -> (..., J', 3) exp-map tokens of the joints that are present."""
  idx = layout.rotation_index()[np.asarray(layout.token_joints, np.int32)]
  present = jnp.asarray(idx >= 0, frames.dtype)
  return frames[..., np.maximum(idx, 0)] * present


class StyleEncoder(nn.Module):
  """Spatial transformer over joints, per frame (sec. 4.2.1, eq. 4-7): (B, N, D) -> (B, N, J * D).

  The model concatenates the N frames' outputs into the spatial feature. Each
  frame is encoded on its own, so a rollout encodes every frame once and keeps
  the window's encodings in its carry (`StylePred.feed`).

  `kernels="fast"` (default) runs `kernels.joint_attention` on the same
  parameter tree that `kernels="plain"` (Flax `Dense` +
  `MultiHeadDotProductAttention`) creates; the two agree to float rounding.
  `scale`: "head" divides scores by sqrt(head width), "model" by sqrt(D) (eq. 6).
  """
  layout: FrameLayout
  token_dim: int = _D.token_dim
  num_heads: int = _D.num_heads
  qkv_dim: int = _D.qkv_dim
  scale: str = _D.attention_scale
  kernels: str = _D.kernels
  dot_vjp: bool = False         # fast kernels: the token projection's gradient as products
  lanes: int = 0                # fast kernels: the attention core in lane layout (kernels._attend)

  def _scale(self) -> float:
    width = self.qkv_dim // self.num_heads if self.scale == "head" else self.token_dim
    return 1.0 / float(np.sqrt(width))

  @nn.compact
  def __call__(self, frames):
    b, n = frames.shape[:2]
    tok = joint_tokens(frames, self.layout)                      # (B, N, J, 3)
    j = tok.shape[-2]
    if self.kernels == "fast":
      dense = self.param("token_embed", lambda k: {
          "kernel": nn.initializers.lecun_normal()(k, (tok.shape[-1], self.token_dim)),
          "bias": jnp.zeros((self.token_dim,))})
      emb = self.param("joint_embed", nn.initializers.normal(0.02), (j, self.token_dim))
      attn = self.param("attention", lambda k: kern.attention_param_tree(
          k, self.num_heads, self.qkv_dim, self.token_dim, self.token_dim))
      a = kern.joint_attention(tok, dense["kernel"], dense["bias"], emb, attn, self._scale(),
                               dot_vjp=self.dot_vjp, lanes=self.lanes)
      return a.reshape(b, n, -1)
    e = nn.Dense(self.token_dim, name="token_embed")(tok)       # E_i (eq. 4 input)
    emb = self.param("joint_embed", nn.initializers.normal(0.02), (j, self.token_dim))
    e = e + emb
    rescale = self._scale() * float(np.sqrt(self.qkv_dim // self.num_heads))
    attention_fn = lambda q, *a, **kw: nn.dot_product_attention(q * rescale, *a, **kw)
    a = nn.MultiHeadDotProductAttention(                         # eq. 4-7
        num_heads=self.num_heads, qkv_features=self.qkv_dim, out_features=self.token_dim,
        attention_fn=attention_fn, name="attention")(e)
    return a.reshape(b, n, -1)                                   # per-frame spatial features


class FCEncoder(nn.Module):
  """Ablation (paper Fig. 4): 3-layer fully connected encoder over the N frames' rotations."""
  layout: FrameLayout
  hidden: Sequence[int] = _D.fc_hidden

  @nn.compact
  def __call__(self, frames):
    tok = joint_tokens(frames, self.layout)
    x = tok.reshape(tok.shape[0], -1)
    return nn.relu(MLP(tuple(self.hidden))(x))


class GMMLatent(nn.Module):
  """Constant-variance GMM latent (eq. 8, 10): M means + softmax weights, fixed sigma.

  `sampling="mean"` (default): F_s = sum_i w_i mu_i + sigma * eps.
  `sampling="component"`: k ~ Cat(w) by straight-through Gumbel-softmax,
  F_s = mu_k + sigma * eps. Deterministic (eval): F_s = sum_i w_i mu_i.
  KL (eq. 10): || sum_i w_i mu_i ||^2.
  Its layer's product is a `deferred.product` (one dW over a training rollout);
  with `fast_products` it runs in `kernels.product_form`'s form for its shape (and for
  `once`, a rollout's last step after its scan).
  """
  num_components: int = _D.num_components
  latent_dim: int = _D.latent_dim
  sigma: float = _D.sigma
  sampling: str = _D.sampling
  temperature: float = 1.0      # on the mixture weights when sampling a component
  fast_products: bool = False   # rounding differs: on with the model's pipeline switch

  @nn.compact
  def __call__(self, h, train: bool, once: bool = False):
    m, l = self.num_components, self.latent_dim
    form = kern.product_form(h.shape[1], h.shape[0], once)             # (rows, in) @ (in, out)
    fast = kern.product_fn(form) if self.fast_products and h.ndim == 2 and form != "plain" else None
    dot = lambda x, k, dims, **kw: deferred.product(
        self, "gmm_product", x, k, fast or (lambda a, b: jax.lax.dot_general(a, b, dims, **kw)))
    p = nn.Dense(m * l + m, name="gmm_params", dot_general=dot)(h)
    mu = p[..., :m * l].reshape(*h.shape[:-1], m, l)
    logits = p[..., m * l:]
    w = jax.nn.softmax(logits, axis=-1)
    mean = jnp.einsum("...m,...ml->...l", w, mu)
    kl = jnp.sum(mean**2, axis=-1)
    if not train:
      return mean, kl
    eps = jax.random.normal(self.make_rng("latent"), mean.shape, mean.dtype)
    if self.sampling == "mean":
      return mean + self.sigma * eps, kl
    g = jax.random.gumbel(self.make_rng("latent"), logits.shape, logits.dtype)
    z = logits / self.temperature + g
    soft = jax.nn.softmax(z, axis=-1)
    hard = jax.nn.one_hot(jnp.argmax(z, -1), m, dtype=soft.dtype)
    onehot = hard + soft - jax.lax.stop_gradient(soft)
    return jnp.einsum("...m,...ml->...l", onehot, mu) + self.sigma * eps, kl


class GaussianLatent(nn.Module):
  """Ablation (paper Fig. 4): vanilla VAE latent with a standard-normal prior."""
  latent_dim: int = _D.latent_dim

  @nn.compact
  def __call__(self, h, train: bool, once: bool = False):
    del once                      # GMMLatent's product-form hint; this Dense is small
    p = nn.Dense(2 * self.latent_dim, name="gauss_params")(h)
    mu, logvar = p[..., :self.latent_dim], jnp.clip(p[..., self.latent_dim:], -10.0, 10.0)
    kl = 0.5 * jnp.sum(jnp.exp(logvar) + mu**2 - 1.0 - logvar, axis=-1)
    if not train:
      return mu, kl
    eps = jax.random.normal(self.make_rng("latent"), mu.shape, mu.dtype)
    return mu + jnp.exp(0.5 * logvar) * eps, kl


class TemporalEncoder(nn.Module):
  """Multi-scale temporal encoder (sec. 4.2.2): two LSTMs over interleaved frames.

  LSTM_1 reads frames 1, 3, 5, ... and LSTM_2 frames 2, 4, ... of the
  window's root position and velocity; their last outputs are concatenated
  and mapped to F_t. `kernels="fast"` runs `kernels.interleaved_lstms` on the
  parameter tree of `kernels="plain"` (two `nn.RNN(OptimizedLSTMCell)`).

  `pipeline="init"` / `"step"` (fast kernels, rollouts): the same F_t through
  `kernels.pipeline_init` / `pipeline_step`, which carry the states of the
  next windows so each step makes one recurrent product per LSTM;
  `"init"` returns that state, `"step"` returns (F_t, state); the step's
  gate pre-activations of the carried LSTM steps are `deferred.product`s.
  `"last"`: a rollout's last window, (F_t, None) without the later windows' steps.
  """
  layout: FrameLayout
  hidden: int = _D.lstm_hidden
  out_dim: int = _D.temporal_dim
  kernels: str = _D.kernels

  @nn.compact
  def __call__(self, frames, state=None, pipeline: str | None = None):
    cols = np.asarray(self.layout.root_columns, np.int32)
    x = frames[..., cols]
    out = nn.Dense(self.out_dim, name="temporal_out")
    if self.kernels == "fast":
      # Flax names the cells of `nn.RNN(OptimizedLSTMCell)` OptimizedLSTMCell_{0,1}.
      trees = [self.param(f"OptimizedLSTMCell_{k}", lambda key: kern.lstm_param_tree(
          key, x.shape[-1], self.hidden)) for k in range(2)]
      if pipeline == "init":
        return kern.pipeline_init(x, *trees)
      if pipeline in ("step", "last"):
        product = lambda k, x, w, fn: deferred.product(self, f"lstm{k + 1}_gates", x, w, fn)
        h, state = kern.pipeline_step(x, state, *trees, product=product, last=pipeline == "last")
        return out(h), state
      h = kern.interleaved_lstms(x, *trees)
    else:
      if pipeline is not None:
        raise ValueError("TemporalEncoder: the rollout pipeline needs kernels='fast'")
      outs = []
      for k, seq in enumerate((x[:, 0::2], x[:, 1::2])):
        rnn = nn.RNN(nn.OptimizedLSTMCell(self.hidden), name=f"lstm{k + 1}")
        outs.append(rnn(seq)[:, -1])
      h = jnp.concatenate(outs, -1)
    return out(h)


class StylePred(nn.Module):
  """The full model: one call maps c_1..c_N to c_{N+1} (eq. 3).

  Returns a dict with `pred` (B, D), `recon` (B, D) or absent, and `kl` (B,).
  Ablations by attribute: `style_encoder=False` (w/o SE), `encoder="fc"`,
  `latent="gaussian"`.
  """
  layout: FrameLayout
  num_cond: int = _D.num_cond
  style_encoder: bool = _D.style_encoder
  encoder: str = _D.encoder
  latent: str = _D.latent
  token_dim: int = _D.token_dim
  num_heads: int = _D.num_heads
  qkv_dim: int = _D.qkv_dim
  fc_hidden: Sequence[int] = _D.fc_hidden
  num_components: int = _D.num_components
  latent_dim: int = _D.latent_dim
  sigma: float = _D.sigma
  sampling: str = _D.sampling
  lstm_hidden: int = _D.lstm_hidden
  temporal_dim: int = _D.temporal_dim
  pred_hidden: Sequence[int] = _D.pred_hidden
  recon_hidden: Sequence[int] = _D.recon_hidden
  pred_init_scale: float = _D.pred_init_scale
  attention_scale: str = _D.attention_scale
  kernels: str = _D.kernels
  sample_temperature: float = 1.0   # GMM weight temperature for component sampling (sample.py)
  stateful: bool = True        # rollout carry: the window and its per-frame style encodings

  def setup(self):
    d = self.layout.dim
    self.temporal = TemporalEncoder(self.layout, self.lstm_hidden, self.temporal_dim, self.kernels)
    if self.style_encoder:
      if self.encoder == "transformer":
        self.style = StyleEncoder(self.layout, self.token_dim, self.num_heads, self.qkv_dim,
                                  self.attention_scale, self.kernels, dot_vjp=self.pipelines_lstm,
                                  lanes=kern.ATTENTION_LANES if self.pipelines_lstm else 0)
      else:
        self.style = FCEncoder(self.layout, tuple(self.fc_hidden))
      if self.latent == "gmm":
        self.latent_head = GMMLatent(self.num_components, self.latent_dim, self.sigma,
                                     self.sampling, self.sample_temperature,
                                     fast_products=self.pipelines_lstm, name="latent")
      else:
        self.latent_head = GaussianLatent(self.latent_dim, name="latent")
      self.recon_decoder = MLP((*self.recon_hidden, d))
    self.pred_decoder = MLP((*self.pred_hidden, d), self.pred_init_scale)

  @property
  def _caches_style(self) -> bool:
    return self.style_encoder and self.encoder == "transformer"

  def _spatial(self, frames):
    """The spatial feature of a window: (B, N * J * D) for the transformer, (B, F) for FC."""
    h = self.style(frames)
    return h.reshape(h.shape[0], -1)

  def style_feature(self, frames):
    """The deterministic style feature F_s of windows (B, N, D) -> (B, |F_s|) (paper Fig. 4)."""
    if not self.style_encoder:
      raise ValueError("style_feature: this model has no style encoder (w/o SE)")
    return self.latent_head(self._spatial(frames), False)[0]

  def _predict(self, frames, spatial, train: bool, f_t=None, once: bool = False,
               later_recon: bool = False) -> dict:
    f_t = self.temporal(frames) if f_t is None else f_t
    out = {}
    if self.style_encoder:
      f_s, kl = self.latent_head(spatial, train, once)
      dec_in = jnp.concatenate([f_s, f_t], -1)
      if later_recon:                # `finish` decodes every step's f_s at once
        out["recon_input"] = f_s
      else:
        out["recon"] = self.recon_decoder(f_s)
      out["kl"] = kl
    else:
      dec_in = f_t
      out["kl"] = jnp.zeros(frames.shape[:1], frames.dtype)
    out["pred"] = frames[:, -1] + self.pred_decoder(dec_in)
    return out

  def __call__(self, frames, train: bool = False):
    chex.assert_rank(frames, 3)
    chex.assert_axis_dimension(frames, 1, self.num_cond)
    chex.assert_axis_dimension(frames, 2, self.layout.dim)
    return self._predict(frames, self._spatial(frames) if self.style_encoder else None, train)

  # Rollout contract (stylepred_jax/rollout.py). The carry is the window, for
  # the transformer encoder its per-frame encodings (sliding the window encodes
  # only the new frame), and with fast kernels from `kernels.PIPELINE_MIN_HIDDEN`
  # on the temporal encoder's in-flight LSTM states of the next windows
  # (`kernels.pipeline_step`). Exact: `step` equals `__call__` on the window
  # (to float rounding with the pipeline, bit for bit without it).
  @property
  def pipelines_lstm(self) -> bool:
    """Whether `step` runs the temporal encoder through `kernels.pipeline_step`.

    The one switch of the paths that change float rounding (the pipeline, the deferred
    weight gradients, the GMM layer's product forms, the one-frame seed encoding, the
    unrolled training scan, the style encoder's token-projection gradient as products and
    its attention in lane layout): off below
    `kernels.PIPELINE_MIN_HIDDEN`, so the `:cpu` runs stay bit-identical to the code that
    made them."""
    return self.kernels == "fast" and self.lstm_hidden >= kern.PIPELINE_MIN_HIDDEN

  @property
  def defers_weight_grads(self) -> bool:
    """Whether training rollouts form the GMM layer's dW and the LSTMs' gate dW once over
    the unroll (`models/deferred.py`); on with the pipeline, so the `:cpu` runs are unchanged,
    and only for the stateful rollout, whose `step` marks the products."""
    return self.stateful and self.pipelines_lstm

  @property
  def unrolls_training_scan(self) -> bool:
    """Whether the training unroll's scan runs as straight-line code (`rollout(unroll=True)`):
    ~7 % off the paper-size train step and ~16 % of its temp memory (docs/performance.md)."""
    return self.pipelines_lstm

  @property
  def deferred_column_blocks(self) -> dict[tuple[str, ...], int]:
    """The LSTMs' recurrent dW formed one gate (H columns) at a time, so that Adam's update
    of a gate overlaps the next gate's product (`deferred.weight_grads`)."""
    return {("temporal", f"lstm{k}_gates"): self.lstm_hidden for k in (1, 2)}

  def deferred_param_grads(self, dw: dict) -> dict:
    """`deferred.weight_grads`'s products, placed in this model's parameter tree."""
    out = {}
    for k in range(2):
      if f"lstm{k + 1}_gates" in dw.get("temporal", {}):
        out.setdefault("temporal", {})[f"OptimizedLSTMCell_{k}"] = kern.gate_param_grads(
            *dw["temporal"][f"lstm{k + 1}_gates"])
    if "latent" in dw:
      out["latent"] = {"gmm_params": {"kernel": dw["latent"]["gmm_product"]}}
    return out

  def init_carry(self, seed):
    chex.assert_rank(seed, 3)
    window = seed[:, -self.num_cond:]
    carry = {"window": window}
    if self._caches_style:
      # From the pipeline width on the seed frames are encoded as B * N one-frame windows,
      # as `feed` encodes each new one: XLA:CPU fuses the (B, N) form's whole attention into
      # one slow library call (82 ms at B 256; docs/performance.md). Same values up to float
      # rounding, hence the same switch as the pipeline.
      b, n, d = window.shape
      seed_frames = window.reshape(b * n, 1, d) if self.pipelines_lstm else window
      carry["style"] = self.style(seed_frames).reshape(b, n, -1)
    if self.pipelines_lstm:
      carry["lstm"] = self.temporal(window, pipeline="init")
    return carry

  @property
  def peels_last_step(self) -> bool:
    """Whether `step(last=True)` does less work than `step` (the pipeline's last window,
    `kernels.pipeline_step`), so that a rollout runs its last step outside the scan."""
    return self.stateful and self.pipelines_lstm

  def step(self, carry, train: bool = False, last: bool = False):
    """(pred, carry, aux) of the window in `carry`; `last` (the rollout's final step): the
    carry returned is not valid for another step."""
    w = carry["window"]
    if self._caches_style:
      spatial = carry["style"].reshape(w.shape[0], -1)
    else:
      spatial = self._spatial(w) if self.style_encoder else None
    f_t = None
    if self.pipelines_lstm:
      f_t, lstm = self.temporal(w, carry["lstm"], pipeline="last" if last else "step")
      carry = dict(carry, lstm=lstm)
    out = self._predict(w, spatial, train, f_t, once=last, later_recon=self.finishes_steps)
    return out["pred"], carry, dict(out, last=w[:, -1])

  @property
  def finishes_steps(self) -> bool:
    """Whether a rollout's steps leave the reconstruction decoder (eq. 8's x~, which nothing
    feeds back) to `finish`, which runs it once over all steps' rows instead of once a step
    (docs/performance.md, twentieth round). On with the pipeline, whose switch marks the
    paths that change float rounding."""
    return self.stateful and self.pipelines_lstm and self.style_encoder

  def finish(self, aux: dict) -> dict:
    """The rollout's stacked per-step aux (steps on axis 0) with `recon` decoded from every
    step's `recon_input` (the sampled f_s) in one call of the decoder."""
    aux = dict(aux)
    aux["recon"] = self.recon_decoder(aux.pop("recon_input"))
    return aux

  def feed(self, carry, frame):
    frame = frame[:, None].astype(carry["window"].dtype)
    new = dict(carry, window=jnp.concatenate([carry["window"][:, 1:], frame], 1))
    if self._caches_style:
      new["style"] = jnp.concatenate([carry["style"][:, 1:], self.style(frame)], 1)
    return new


# The values each string field of `StylePred` may take (checked when built from a config).
CHOICES = {"encoder": ("transformer", "fc"), "latent": ("gmm", "gaussian"),
           "sampling": ("mean", "component"), "attention_scale": ("head", "model"),
           "kernels": ("fast", "plain")}


@register_model("stylepred")
def build_stylepred(cfg, layout: FrameLayout) -> StylePred:
  """The paper's model from `config.model`: its fields are the keys at the top of the block."""
  if not layout.root_columns:
    raise ValueError("config.model.name='stylepred': the temporal encoder needs root "
                     "position/velocity columns, and the dataset layout has none")
  for key, allowed in CHOICES.items():
    choice(cfg, key, allowed)
  return from_block(StylePred, cfg, "model", layout=layout)
