"""Evaluation on labelled test clips: seeded windows, one batched rollout, Euler error."""
from __future__ import annotations

import json
import os
from typing import Callable, Mapping

import jax
import jax.numpy as jnp
import numpy as np

from stylepred_jax import metrics
from stylepred_jax.data.pipeline import MotionDataset, Normalizer, sample_windows
from stylepred_jax.layout import FrameLayout


def predict_in_chunks(predict: Callable, params, seeds: np.ndarray, horizon: int,
                      chunk: int) -> np.ndarray:
  """Batched rollout in fixed-size chunks (the last padded) so it compiles once."""
  s = seeds.shape[0]
  chunk = min(chunk, s)
  out = []
  for i in range(0, s, chunk):
    x = seeds[i:i + chunk]
    pad = chunk - x.shape[0]
    if pad:
      x = np.concatenate([x, np.repeat(x[-1:], pad, 0)], 0)
    out.append(np.asarray(predict(params, jnp.asarray(x), horizon))[:chunk - pad])
  return np.concatenate(out, 0)


def method_errors(predict: Callable, params, norm: Normalizer, layout: FrameLayout,
                  windows: np.ndarray, past: int, horizon: int, chunk: int) -> np.ndarray:
  """(S, past + horizon, D) raw windows -> (S, horizon) Euler errors of one method.

  Ground truth goes through normalise -> denormalise like the predictions, so
  dropped dimensions sit at their training mean on both sides (Martinez).
  """
  x = norm.normalize(windows)
  pred = predict_in_chunks(predict, params, x[:, :past], horizon, chunk)
  pred_full = norm.denormalize(pred)
  gt_full = norm.denormalize(x[:, past:past + horizon])
  return np.asarray(metrics.euler_error(jnp.asarray(pred_full), jnp.asarray(gt_full), layout))


def evaluate_labelled(methods: Mapping[str, tuple[Callable, object]], dataset: MotionDataset,
                      norm: Normalizer, ecfg, split: str = "test") -> dict:
  """Per-horizon errors (mean, bootstrap CI) of each method, overall and per label."""
  past, horizon = int(ecfg.past), int(ecfg.horizon)
  windows, labs = sample_windows(dataset.clips[split], dataset.labels[split], past + horizon,
                                 int(ecfg.windows_per_label), int(ecfg.seed))
  hms = [h for h in metrics.HORIZONS_MS if h * dataset.fps / 1000.0 <= horizon]
  frames = metrics.horizon_frames(dataset.fps, hms)
  res = {"dataset": dataset.name, "split": split, "horizons_ms": hms, "methods": {},
         "per_label": {}}
  for name, (predict, params) in methods.items():
    err = method_errors(predict, params, norm, dataset.layout, windows, past, horizon,
                        int(ecfg.batch_size))
    res["methods"][name] = metrics.summarize(err, frames, seed=int(ecfg.seed))
    res["per_label"][name] = {
        dataset.label_names[l]: metrics.summarize(err[labs == l], frames, seed=int(ecfg.seed))
        for l in np.unique(labs)}
  return res


def _fmt(m: Mapping, i: int) -> str:
  lo, hi = m["ci95"][i]
  return f"{m['mean'][i]:.3f} [{lo:.3f}, {hi:.3f}]"


def results_markdown(res: Mapping) -> str:
  hms = res["horizons_ms"]
  head = "| method | " + " | ".join(f"{h} ms" for h in hms) + " | n |"
  sep = "|---" * (len(hms) + 2) + "|"
  lines = [f"Euler-angle error on `{res['dataset']}` ({res.get('split', 'test')} split), "
           f"mean [95% bootstrap CI]", "", head, sep]
  for name, m in res["methods"].items():
    lines.append(f"| {name} | " + " | ".join(_fmt(m, i) for i in range(len(hms))) + f" | {m['n']} |")
  if res.get("per_label"):
    lines += ["", "Per style:", "", "| style | method | " + " | ".join(f"{h}" for h in hms) + " |",
              "|---" * (len(hms) + 2) + "|"]
    names = list(res["per_label"])
    for lab in res["per_label"][names[0]]:
      for name in names:
        m = res["per_label"][name][lab]
        lines.append(f"| {lab} | {name} | " + " | ".join(f"{v:.3f}" for v in m["mean"]) + " |")
  return "\n".join(lines) + "\n"


def write_results(res: Mapping, workdir: str, stem: str = "results") -> tuple[str, str]:
  d = os.path.join(workdir, "eval")
  os.makedirs(d, exist_ok=True)
  jp, mp = os.path.join(d, f"{stem}.json"), os.path.join(d, f"{stem}.md")
  with open(jp, "w") as f:
    json.dump(res, f, indent=1)
  with open(mp, "w") as f:
    f.write(results_markdown(res))
  return jp, mp
