"""Training loss of the paper (eq. 9-10), averaged over the K unrolled steps."""
from __future__ import annotations

from typing import Mapping

import jax.numpy as jnp

# The weighted terms of eq. 9: `config.train.loss_weights` has one key per term (values there).
LOSS_TERMS = ("kl", "pre", "recon", "smooth")


def _sq(x):
  return jnp.sum(jnp.square(x), axis=-1)


def motion_loss(out: Mapping[str, jnp.ndarray], frames: jnp.ndarray, num_cond: int,
                weights: Mapping[str, float]) -> tuple[jnp.ndarray, dict[str, jnp.ndarray]]:
  """L = w_kl L_KL + w_pre L_pre + w_recon L_recon + w_smooth L_smooth (eq. 9).

  Args:
    out: per-step model outputs stacked on axis 1: `pred` (B, K, D), `last`
      (B, K, D) the window's last frame, optional `recon` (B, K, D), `kl` (B, K).
    frames: (B, N + K, D) ground-truth window (normalised features).
    num_cond: N.
    weights: `kl`, `pre`, `recon`, `smooth`.

  Squared norms sum over features and average over batch and steps. In
  L_smooth, x~_N is the reconstruction decoder's output (the model's own
  estimate of x_N); without a style encoder it is the window's last frame.
  """
  k = out["pred"].shape[1]
  x_next = frames[:, num_cond:num_cond + k]
  x_last = frames[:, num_cond - 1:num_cond - 1 + k]
  pred = out["pred"]
  terms = {"l_pre": jnp.mean(_sq(x_next - pred))}
  zero = jnp.zeros((), pred.dtype)
  if "recon" in out:
    terms["l_recon"] = jnp.mean(_sq(x_last - out["recon"]))
    last_hat = out["recon"]
  else:
    terms["l_recon"] = zero
    last_hat = out["last"]
  terms["l_smooth"] = jnp.mean(_sq((x_next - x_last) - (pred - last_hat)))
  terms["l_kl"] = jnp.mean(out["kl"]) if "kl" in out else zero
  total = (weights["kl"] * terms["l_kl"] + weights["pre"] * terms["l_pre"]
           + weights["recon"] * terms["l_recon"] + weights["smooth"] * terms["l_smooth"])  # eq. 9
  return total, terms


def mse_loss(pred: jnp.ndarray, target: jnp.ndarray) -> tuple[jnp.ndarray, dict[str, jnp.ndarray]]:
  """Mean squared error over every element (Martinez seq2seq, TP-RNN; docs/baselines.md)."""
  l = jnp.mean(jnp.square(pred - target))
  z = jnp.zeros((), pred.dtype)
  return l, {"l_pre": l, "l_recon": z, "l_smooth": z, "l_kl": z}


def joint_position_loss(pred: jnp.ndarray, target: jnp.ndarray) -> tuple[jnp.ndarray, dict[str, jnp.ndarray]]:
  """siMLPe's loss (Guo et al. 2023, sec. 3.3): mean L2 distance per joint plus the same on
  frame-to-frame velocities; (B, T, 3J) positions. Reported as l_pre and l_smooth."""
  b, t, d = pred.shape
  p, g = pred.reshape(b, t, d // 3, 3), target.reshape(b, t, d // 3, 3)
  pos = jnp.mean(_norm(p - g))
  vel = jnp.mean(_norm(jnp.diff(p, axis=1) - jnp.diff(g, axis=1)))
  z = jnp.zeros((), pred.dtype)
  return pos + vel, {"l_pre": pos, "l_recon": z, "l_smooth": vel, "l_kl": z}


def _norm(x: jnp.ndarray) -> jnp.ndarray:
  """L2 norm over the last axis with gradient 0 at 0 (as torch.norm), not NaN."""
  sq = jnp.sum(jnp.square(x), axis=-1)
  pos = sq > 0
  return jnp.where(pos, jnp.sqrt(jnp.where(pos, sq, 1.0)), 0.0)
