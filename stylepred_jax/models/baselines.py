"""Parameter-free baselines under the same rollout contract (docs/baselines.md).

Zero-velocity (Martinez et al. 2017): the next frame is the last frame.
Constant-velocity: the next frame continues the last frame-to-frame change.
"""
from __future__ import annotations

import chex
import flax.linen as nn

from stylepred_jax.layout import FrameLayout
from stylepred_jax.models.registry import register_model


class ZeroVelocity(nn.Module):
  layout: FrameLayout
  num_cond: int = 1

  @nn.compact
  def __call__(self, frames, train: bool = False):
    chex.assert_rank(frames, 3)
    return {"pred": frames[:, -1]}


class ConstantVelocity(nn.Module):
  layout: FrameLayout
  num_cond: int = 2

  @nn.compact
  def __call__(self, frames, train: bool = False):
    chex.assert_rank(frames, 3)
    return {"pred": 2.0 * frames[:, -1] - frames[:, -2]}


@register_model("zero_velocity", trainable=False)
def build_zero_velocity(cfg, layout: FrameLayout) -> nn.Module:
  return ZeroVelocity(layout)


@register_model("constant_velocity", trainable=False)
def build_constant_velocity(cfg, layout: FrameLayout) -> nn.Module:
  return ConstantVelocity(layout)
