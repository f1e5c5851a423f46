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


def _euler_space(ws, *frames: np.ndarray):
  """Euler angles over NPSS's first second, unwrapped over time where the set's angles wrap."""
  from stylepred_jax import metrics
  k = metrics.npss_frames(ws.fps, ws.horizon)
  out = [np.asarray(a, np.float64)[..., :k, :] for a in frames]
  return [np.unwrap(a, axis=-2) for a in out] if ws.wrap_euler else out


def sample_report(p, ws, num_samples: int, rng: jax.Array, weight_temperature: float = 1.0,
                  sigma_temperature: float = 1.0, seed: int = 0) -> tuple[dict, dict]:
  """(summary, arrays) of `num_samples` futures of every window of `ws` from predictor `p`.

  The summary has best-of-S, mean-of-S and the deterministic prediction's Euler error
  (t-intervals over the set's units, `metrics.summarize`), APD diversity in the
  metric's own space (Euler angles of the scored joints, radians, wrap-aware where
  the set's angles wrap) and NPSS as the evaluation computes it. `arrays`: raw
  `samples` (S, B, T, D), `ground_truth`, `deterministic`.
  """
  from stylepred_jax import metrics
  seeds = p.norm.normalize(ws.windows[:, :ws.past])
  s = np.asarray(sample_futures(p.model, p.params, seeds, ws.horizon, num_samples, rng,
                                weight_temperature, sigma_temperature))
  raw = p.norm.denormalize(s)                                     # (S, B, T, D)
  gt = p.norm.denormalize(p.norm.normalize(ws.windows[:, ws.past:]))
  det = p.predict(ws.windows[:, :ws.past], ws.horizon)
  hms, frames = metrics.scored_horizons(ws.fps, ws.horizon)
  err = np.stack([np.asarray(metrics.euler_error(r, gt, p.layout, ws.wrap_euler)) for r in raw])
  det_err = np.asarray(metrics.euler_error(det, gt, p.layout, ws.wrap_euler))
  e_s = np.stack([np.asarray(metrics.to_euler(r, p.layout)) for r in raw])      # (S, B, T, E)
  e_gt, e_det = (np.asarray(metrics.to_euler(x, p.layout)) for x in (gt, det))
  apd_rad = float(apd(e_s, wrap=ws.wrap_euler).mean())
  e_gt, e_s, e_det = _euler_space(ws, e_gt, e_s, e_det)
  summ = lambda e: metrics.summarize(e, list(frames), ws.clusters, int(seed))  # noqa: E731
  res = {"num_samples": int(num_samples), "windows": int(len(gt)), "horizons_ms": hms,
         "unit": "radians", "n_clusters": int(len(np.unique(ws.clusters))),
         "weight_temperature": float(weight_temperature), "sigma_temperature": float(sigma_temperature),
         "best_of_s": summ(err.min(0)), "mean_of_s": summ(err.mean(0)), "deterministic": summ(det_err),
         "apd_diversity_rad": apd_rad,
         "npss_samples": float(np.mean([metrics.npss(e, e_gt) for e in e_s])),
         "npss_deterministic": metrics.npss(e_det, e_gt)}
  return res, {"samples": raw, "ground_truth": gt, "deterministic": det}


def fan_csv(ws, arrays: dict, col: int) -> str:
  """Window 0's past, ground truth, deterministic prediction and samples of frame column `col`."""
  raw, gt, det = arrays["samples"], arrays["ground_truth"], arrays["deterministic"]
  n_s = len(raw)
  rows = [",".join([str(t), f"{v:.6f}", "", ""] + [""] * n_s)
          for t, v in zip(np.arange(-ws.past + 1, 1), ws.windows[0, :ws.past, col])]
  rows += [",".join([str(t), "", f"{gt[0, i, col]:.6f}", f"{det[0, i, col]:.6f}"]
                    + [f"{raw[k, 0, i, col]:.6f}" for k in range(n_s)])
           for i, t in enumerate(np.arange(1, ws.horizon + 1))]
  return (f"# window 0 ({ws.label_names[ws.labels[0]]}), frame column {col} (an exp-map component, "
          f"radians)\n" + ",".join(["frame", "past", "ground_truth", "deterministic"]
                                   + [f"sample_{k}" for k in range(n_s)])
          + "\n" + "\n".join(rows) + "\n")


def write_samples(out: str, p, ws, res: dict, arrays: dict) -> list[str]:
  """OUT/samples.{npz,json}, fan.csv and (with matplotlib) fan.png; returns the paths."""
  import os
  from stylepred_jax import io_util, plotting
  io_util.atomic_savez(os.path.join(out, "samples.npz"),
                       samples=arrays["samples"].astype(np.float32),
                       ground_truth=arrays["ground_truth"].astype(np.float32),
                       past=ws.windows[:, :ws.past], labels=ws.labels)
  io_util.atomic_write_json(os.path.join(out, "samples.json"), res)
  joint = p.layout.scored_joints[0]
  col = p.layout.rot_columns[joint][0]
  io_util.atomic_write_text(os.path.join(out, "fan.csv"), fan_csv(ws, arrays, col))
  paths = [os.path.join(out, f) for f in ("samples.npz", "samples.json", "fan.csv")]
  png = os.path.join(out, "fan.png")
  if plotting.fan_plot(png, ws, arrays, col, p.layout.joint_names[joint]):
    paths.append(png)
  return paths


def samples_table(res: dict) -> str:
  """The summary as one markdown table (radians; best-of-S, mean-of-S, deterministic)."""
  hms = res["horizons_ms"]
  cell = lambda s, i: (f"{s['mean'][i]:.3f}" + (f" [{s['ci95'][i][0]:.3f}, {s['ci95'][i][1]:.3f}]"  # noqa: E731
                                                  if s["ci95"][i][0] is not None else ""))
  lines = [f"{res['num_samples']} samples of {res['windows']} windows ({res['n_clusters']} clips); "
           f"Euler-angle error ({res['unit']}), mean [95% interval]", "",
           "| prediction | " + " | ".join(f"{h} ms" for h in hms) + " |", "|---" * (len(hms) + 1) + "|"]
  for key, name in (("best_of_s", "best of S"), ("mean_of_s", "mean of S"),
                    ("deterministic", "deterministic (mixture mean)")):
    lines.append(f"| {name} | " + " | ".join(cell(res[key], i) for i in range(len(hms))) + " |")
  lines += ["", f"diversity (APD, rad): {res['apd_diversity_rad']:.3f}; NPSS: samples "
            f"{res['npss_samples']:.3f}, deterministic {res['npss_deterministic']:.3f}"]
  return "\n".join(lines)
