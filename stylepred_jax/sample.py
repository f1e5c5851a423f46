"""Several plausible futures from the GMM style latent (docs/sampling.md).

The deterministic prediction uses F_s = sum_i w_i mu_i, the mixture's mean.
A sample draws a component k ~ Cat(softmax(logits / tau_w)) and
F_s = mu_k + tau_sigma * sigma * eps once per rollout step, so each rollout
is one stylized future the model finds plausible. All samples are one
jitted, vmapped `lax.scan`.
"""
from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from stylepred_jax.models.stylepred import StylePred
from stylepred_jax.rollout import rollout


def sampling_model(model: StylePred, weight_temperature: float = 1.0,
                   sigma_temperature: float = 1.0) -> StylePred:
  """The same module (same params) drawing one GMM component per latent sample."""
  if not isinstance(model, StylePred) or not model.style_encoder or model.latent != "gmm":
    raise ValueError("sample_futures needs the paper's model with its GMM style latent")
  return model.clone(sampling="component", sample_temperature=float(weight_temperature),
                     sigma=float(model.sigma * sigma_temperature))


@functools.partial(jax.jit, static_argnames=("model", "horizon", "num_samples"))
def _sample(model, params, seeds, horizon: int, num_samples: int, rng):
  keys = jax.random.split(rng, num_samples)
  return jax.vmap(lambda k: rollout(model, params, seeds, horizon, train=True, rng=k)[0])(keys)


def sample_futures(model: StylePred, params, seeds: jnp.ndarray, horizon: int, num_samples: int,
                   rng: jax.Array, weight_temperature: float = 1.0,
                   sigma_temperature: float = 1.0) -> jnp.ndarray:
  """(B, T0, D) normalised seed frames -> (num_samples, B, horizon, D) sampled futures."""
  m = sampling_model(model, weight_temperature, sigma_temperature)
  return _sample(m, params, jnp.asarray(seeds), int(horizon), int(num_samples), rng)


def apd(samples: np.ndarray, wrap: bool = False) -> np.ndarray:
  """Average pairwise distance between samples (diversity), per sequence: (S, B, T, D) -> (B,).

  The mean over sample pairs of the L2 distance of the whole flattened future.
  With `wrap` (angles), each difference is taken modulo 2 pi into (-pi, pi],
  as the wrap-aware Euler error does.
  """
  s = np.asarray(samples, np.float64)
  n = s.shape[0]
  flat = s.reshape(n, s.shape[1], -1)
  total = np.zeros(s.shape[1])
  for i in range(n - 1):                                           # each unordered pair once
    diff = flat[i + 1:] - flat[i]                                  # (n - 1 - i, B, T * D)
    if wrap:
      diff = np.mod(diff + np.pi, 2 * np.pi) - np.pi
    total += np.linalg.norm(diff, axis=-1).sum(0)
  return total / max(n * (n - 1) / 2, 1)
