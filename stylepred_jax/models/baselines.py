"""Parameter-free baselines under the same rollout contract (SPEC s.4).

Zero-velocity (Martinez et al. 2017): the next frame is the last frame.
Constant-velocity: the next frame continues the last frame-to-frame change.
"""
from __future__ import annotations

import chex
import flax.linen as nn

from stylepred_jax.layout import FrameLayout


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
