"""Evaluation on labelled test clips: seeded windows, one batched rollout, Euler error."""
from __future__ import annotations

import json
import os
from typing import Callable, Mapping

import jax.numpy as jnp
import numpy as np

from stylepred_jax import metrics
from stylepred_jax.data.pipeline import MotionDataset, Normalizer, append_one_hot, sample_windows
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
                  windows: np.ndarray, past: int, horizon: int, chunk: int,
                  wrap: bool = False) -> np.ndarray:
  """(S, past + horizon, D) raw windows -> (S, horizon) Euler errors of one method.

  Ground truth goes through normalise -> denormalise like the predictions, so
  dropped dimensions sit at their training mean on both sides (Martinez).
  """
  x = norm.normalize(windows)
  pred = predict_in_chunks(predict, params, x[:, :past], horizon, chunk)
  pred_full = norm.denormalize(pred)
  gt_full = norm.denormalize(x[:, past:past + horizon])
  return np.asarray(metrics.euler_error(jnp.asarray(pred_full), jnp.asarray(gt_full), layout, wrap))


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
                        int(ecfg.batch_size), bool(ecfg.get("wrap_euler", False)))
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


def styles_markdown(res: Mapping) -> str:
  """Paper Table 4 layout: one row per style and method, mean [CI], then the average."""
  hms = res["horizons_ms"]
  lines = [f"Euler-angle error per style on `{res['dataset']}` ({res.get('split', 'test')} "
           f"clips), mean [95% bootstrap CI]", "",
           "| style | method | " + " | ".join(f"{h} ms" for h in hms) + " | n |",
           "|---" * (len(hms) + 3) + "|"]
  names = list(res["per_label"])
  for lab in res["per_label"][names[0]]:
    for name in names:
      m = res["per_label"][name][lab]
      lines.append(f"| {lab} | {name} | " + " | ".join(_fmt(m, i) for i in range(len(hms)))
                   + f" | {m['n']} |")
  for name in names:
    m = res["methods"][name]
    lines.append(f"| **average** | {name} | " + " | ".join(_fmt(m, i) for i in range(len(hms)))
                 + f" | {m['n']} |")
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


def evaluate_h36m(methods: Mapping[str, tuple[Callable, object]], dataset: MotionDataset,
                  norm: Normalizer, data_cfg, ecfg, num: int) -> dict:
  """The Martinez/SRNN Euler protocol on S5 (SPEC s.4), every method in one batched pass.

  For each available action, `num` seeded windows (8: the published protocol;
  256: 128 per subaction); 50 frames condition (the model sees the last N),
  25 are predicted. Returns {method: per-action results} plus missing actions.
  """
  from stylepred_jax.data import h36m
  actions = tuple(data_cfg.get("actions") or h36m.ACTIONS)
  cache = data_cfg.get("cache_dir", "") or ""
  cache = None if cache == "none" else cache
  wins, ok, missing = [], [], []
  for a in actions:
    try:
      w = h36m.srnn_test_windows(data_cfg.root, a, num=num, cache_dir=cache,
                                 subject=int(data_cfg.get("srnn_subject", 5)))
    except h36m.H36MFileError as e:
      missing.append({"action": a, "reason": str(e)})
      continue
    w = np.stack([h36m.with_root_velocity(x) for x in w])
    if dataset.label_one_hot:
      w = append_one_hot(w, dataset.label_names.index(a), len(dataset.label_names))
    wins.append(w)
    ok.append(a)
  frames = metrics.horizon_frames(h36m.FPS)
  out = {"protocol": f"srnn{num}", "horizons_ms": list(metrics.HORIZONS_MS),
         "missing_actions": [m["action"] for m in missing], "missing_detail": missing,
         "methods": {}}
  if not ok:
    return out
  allw = np.concatenate(wins, 0)                                   # (A * num, 75, 102)
  for name, (predict, params) in methods.items():
    err = method_errors(predict, params, norm, dataset.layout, allw, 50, 25, int(ecfg.batch_size))
    err = err.reshape(len(ok), num, 25)
    out["methods"][name] = {a: metrics.summarize(err[i], frames, seed=int(ecfg.seed))
                            for i, a in enumerate(ok)}
  return out


def h36m_method_json(res: Mapping, method: str) -> dict:
  """The per-method file layout: {"method", "protocol", "horizons_ms", "actions", "missing_actions"}."""
  others = {k: v for k, v in res["methods"].items() if k != method}
  return {"method": method, "protocol": res["protocol"], "horizons_ms": res["horizons_ms"],
          "actions": res["methods"].get(method, {}), "missing_actions": res["missing_actions"],
          "baselines": others}


def h36m_markdown(res: Mapping) -> str:
  hms = res["horizons_ms"]
  lines = [f"Human3.6M Euler-angle error, protocol `{res['protocol']}` "
           f"(S5, mean [95% bootstrap CI over sequences])", ""]
  names = list(res["methods"])
  if names:
    actions = list(res["methods"][names[0]])
    lines += ["| action | method | " + " | ".join(f"{h} ms" for h in hms) + " | n |",
              "|---" * (len(hms) + 3) + "|"]
    for a in actions:
      for name in names:
        m = res["methods"][name][a]
        lines.append(f"| {a} | {name} | " + " | ".join(_fmt(m, i) for i in range(len(hms)))
                     + f" | {m['n']} |")
  if res["missing_actions"]:
    lines += ["", "Not evaluated (files missing): " + ", ".join(res["missing_actions"])]
  return "\n".join(lines) + "\n"


def write_h36m(res: Mapping, workdir: str, method: str) -> tuple[str, str]:
  d = os.path.join(workdir, "eval")
  os.makedirs(d, exist_ok=True)
  stem = res["protocol"]
  jp, mp = os.path.join(d, f"{stem}.json"), os.path.join(d, f"{stem}.md")
  with open(jp, "w") as f:
    json.dump(h36m_method_json(res, method), f, indent=1)
  with open(mp, "w") as f:
    f.write(h36m_markdown(res))
  return jp, mp
