"""Model registry: `config.model.name` selects the module (models are configs, not forks)."""
from __future__ import annotations

import flax.linen as nn

from stylepred_jax.layout import FrameLayout
from stylepred_jax.models.baselines import ConstantVelocity, ZeroVelocity
from stylepred_jax.models.rnn_baselines import TPRNN, Seq2Seq
from stylepred_jax.models.stylepred import StylePred

MODELS = ("stylepred", "zero_velocity", "constant_velocity", "seq2seq", "tprnn")
TRAINABLE = {"stylepred": True, "zero_velocity": False, "constant_velocity": False,
             "seq2seq": True, "tprnn": True}


def _choice(cfg, key, allowed):
  v = cfg.get(key)
  if v not in allowed:
    raise ValueError(f"config.model.{key}={v!r}; expected one of {list(allowed)}")
  return v


def build_model(cfg, layout: FrameLayout) -> nn.Module:
  """`config.model` + the dataset's (reduced) layout -> a Flax module."""
  name = _choice(cfg, "name", MODELS)
  if name == "zero_velocity":
    return ZeroVelocity(layout)
  if name == "constant_velocity":
    return ConstantVelocity(layout)
  if name == "seq2seq":
    return Seq2Seq(layout, num_cond=cfg.num_cond, hidden=cfg.rnn_hidden)
  if name == "tprnn":
    return TPRNN(layout, num_cond=cfg.num_cond, hidden=cfg.rnn_hidden, alpha=cfg.tprnn_alpha)
  if not layout.root_columns:
    raise ValueError("the temporal encoder needs root position/velocity columns, "
                     "and the dataset layout has none")
  return StylePred(
      layout=layout, num_cond=cfg.num_cond, style_encoder=cfg.style_encoder,
      encoder=_choice(cfg, "encoder", ("transformer", "fc")),
      latent=_choice(cfg, "latent", ("gmm", "gaussian")),
      token_dim=cfg.token_dim, num_heads=cfg.num_heads, qkv_dim=cfg.qkv_dim,
      fc_hidden=tuple(cfg.fc_hidden), num_components=cfg.num_components,
      latent_dim=cfg.latent_dim, sigma=cfg.sigma,
      sampling=_choice(cfg, "sampling", ("mean", "component")),
      lstm_hidden=cfg.lstm_hidden, temporal_dim=cfg.temporal_dim,
      pred_hidden=tuple(cfg.pred_hidden), recon_hidden=tuple(cfg.recon_hidden),
      pred_init_scale=cfg.pred_init_scale)


def is_trainable(cfg) -> bool:
  return TRAINABLE[cfg.name]
