"""Several methods under one protocol: one table, paired differences, plots (docs/results.md).

Each method trains in WORKDIR/<method> (resuming by itself) with the same
config plus its preset's overrides (`stylepred_jax.presets`). With
`budget_frames`, every trained method gets the same number of predicted
training frames (batch x K x steps), not the same number of steps.
`compare` writes WORKDIR/compare.{json,md,csv} with

  tables[set][label][method] = summary                    (cluster-bootstrap CI)
  paired[set][label]["A - B"] = {mean, ci95, excludes_zero, n, n_clusters}

where each paired entry is the per-horizon mean of A's minus B's error over
the *same* windows, and, with matplotlib (`viz` extra), compare.png and
nsweep.png.
"""
from __future__ import annotations

import io
import itertools
import math
import os
import time

import numpy as np
from absl import logging

from stylepred_jax import io_util, metrics
from stylepred_jax.evaluation import report
from stylepred_jax.experiment import train_and_evaluate
from stylepred_jax.models import is_trainable
from stylepred_jax.presets import DISPLAY, check_presets, preset_config


def budget_steps(cfg, budget_frames: int) -> int:
  return max(1, math.ceil(budget_frames / (int(cfg.train.batch_size) * int(cfg.train.unroll))))


def compare(config, workdir: str, methods: list[str], budget_frames: int = 0,
            pairs: list[tuple[str, str]] | None = None) -> dict:
  check_presets(methods)
  tables, budget, errors, fps, horizons = {}, {}, {}, {}, {}
  res = None
  for name in methods:
    cfg = preset_config(config, name)
    if budget_frames and is_trainable(cfg.model):
      with cfg.unlocked():
        cfg.train.num_steps = budget_steps(cfg, budget_frames)
        cfg.train.steps_per_epoch = 0
    logging.info("=== %s (model %s) ===", name, cfg.model.name)
    sub = os.path.join(workdir, name)
    t = time.time()
    res = train_and_evaluate(cfg, sub)
    key = cfg.model.name
    if is_trainable(cfg.model):
      tt = io_util.read_json(os.path.join(sub, "train_time.json"))
      budget[name] = {"steps": int(cfg.train.num_steps), "batch": int(cfg.train.batch_size),
                      "unroll": int(cfg.train.unroll),
                      "frames": int(cfg.train.num_steps) * int(cfg.train.batch_size) * int(cfg.train.unroll),
                      "train_seconds": tt["seconds"], "checkpoint": res["checkpoint"]}
    else:
      budget[name] = {"steps": 0, "frames": 0, "train_seconds": 0.0}
    budget[name]["wall_seconds_this_call"] = time.time() - t
    errs = report.load_errors(sub)
    for set_name, s in res["sets"].items():
      horizons[set_name] = s["horizons_ms"]
      fps.setdefault(set_name, s["fingerprint"])
      if fps[set_name] != s["fingerprint"]:
        raise RuntimeError(f"{name}: set {set_name} scored other windows than the first method "
                           f"(fingerprint {s['fingerprint']} vs {fps[set_name]}); not comparable")
      for lab, by_method in s["labels"].items():
        tables.setdefault(set_name, {}).setdefault(lab, {})[name] = by_method[key]
      errors[(set_name, name)] = errs[f"{set_name}/{key}"]
      errors[(set_name, "_labels")] = errs[f"{set_name}/labels"]
      errors[(set_name, "_clusters")] = errs[f"{set_name}/clusters"]
      errors[(set_name, "_label_names")] = [l for l in s["labels"] if l != "average"]
  pairs = pairs or list(itertools.combinations(methods, 2))
  paired = {}
  for set_name in tables:
    labs, clus = errors[(set_name, "_labels")], errors[(set_name, "_clusters")]
    frames = metrics.horizon_frames(res["sets"][set_name]["fps"], horizons[set_name])
    names = errors[(set_name, "_label_names")]
    for a, b in pairs:
      ea, eb = errors[(set_name, a)], errors[(set_name, b)]
      entry = paired.setdefault(set_name, {})
      entry.setdefault("average", {})[f"{a} - {b}"] = metrics.paired_summary(ea, eb, frames, clus)
      for li in np.unique(labs):
        sel = labs == li
        entry.setdefault(names[list(np.unique(labs)).index(li)], {})[f"{a} - {b}"] = \
            metrics.paired_summary(ea[sel], eb[sel], frames, clus[sel])
  out = {"dataset": config.data.name, "protocol": config.eval.protocol, "unit": report.UNIT,
         "horizons_ms": horizons, "methods": methods, "display": {m: DISPLAY.get(m, m) for m in methods},
         "budget_frames": int(budget_frames), "budget": budget, "tables": tables, "paired": paired,
         "default_num_cond": int(config.model.num_cond)}
  io_util.atomic_write_json(os.path.join(workdir, "compare.json"), out)
  io_util.atomic_write_text(os.path.join(workdir, "compare.md"), compare_markdown(out))
  io_util.atomic_write_text(os.path.join(workdir, "compare.csv"), compare_csv(out))
  _plots(out, workdir)
  return out


def _cell(m, i) -> str:
  return report._cell(m, i)


def compare_markdown(out: dict) -> str:
  lines = []
  for set_name, by_label in out["tables"].items():
    hms = out["horizons_ms"][set_name]
    lines += [f"## {out['dataset']}: {set_name}", "",
              f"Euler-angle error ({out['unit']}), mean [95% cluster-bootstrap CI].", "",
              "| label | method | " + " | ".join(f"{h} ms" for h in hms) + " | n | n_clusters |",
              "|---" * (len(hms) + 4) + "|"]
    labels = [l for l in by_label if l != "average"] + ["average"]
    for lab in labels:
      for name, m in by_label[lab].items():
        lab_txt = f"**{lab}**" if lab == "average" else lab
        lines.append(f"| {lab_txt} | {out['display'].get(name, name)} | "
                     + " | ".join(_cell(m, i) for i in range(len(hms))) + f" | {m['n']} | {m['n_clusters']} |")
    lines += ["", f"Paired differences A - B on the same windows (average over labels); "
              f"**bold** where the 95% CI excludes 0 (negative: A has the lower error).", "",
              "| A - B | " + " | ".join(f"{h} ms" for h in hms) + " | n_clusters |",
              "|---" * (len(hms) + 2) + "|"]
    for pair, m in out["paired"].get(set_name, {}).get("average", {}).items():
      cells = []
      for i in range(len(hms)):
        lo, hi = m["ci95"][i]
        c = (f"{m['mean'][i]:+.3f} [{lo:+.3f}, {hi:+.3f}]" if lo is not None
             else f"{m['mean'][i]:+.3f} [n/a]")
        cells.append(f"**{c}**" if m["excludes_zero"][i] else c)
      lines.append(f"| {pair} | " + " | ".join(cells) + f" | {m['n_clusters']} |")
    lines.append("")
  if out.get("budget"):
    lines += ["Budget per method: steps x batch x K = predicted training frames; training wall time.", "",
              "| method | steps | batch | K | frames | training |", "|---|---|---|---|---|---|"]
    for name, b in out["budget"].items():
      if b.get("frames"):
        lines.append(f"| {out['display'].get(name, name)} | {b['steps']} | {b['batch']} | {b['unroll']} "
                     f"| {b['frames']} | {b['train_seconds'] / 60:.1f} min |")
    lines.append("")
  return "\n".join(lines)


def compare_csv(out: dict) -> str:
  buf = io.StringIO()
  buf.write(f"# Euler-angle error in {out['unit']}; ci = 95% cluster bootstrap\n")
  buf.write("set,label,method,horizon_ms,mean,ci_low,ci_high,n,n_clusters\n")
  for set_name, by_label in out["tables"].items():
    for lab, by_method in by_label.items():
      for name, m in by_method.items():
        for i, h in enumerate(out["horizons_ms"][set_name]):
          lo, hi = (("" if v is None else f"{v:.6f}") for v in m["ci95"][i])
          buf.write(f"{set_name},{lab},{name},{h},{m['mean'][i]:.6f},{lo},{hi},{m['n']},"
                    f"{m['n_clusters']}\n")
  return buf.getvalue()


def _plots(out: dict, workdir: str) -> None:
  try:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
  except ImportError:
    logging.warning("matplotlib not installed (pip install -e '.[viz]'): no plots")
    return
  set_name = list(out["tables"])[-1]
  hms = out["horizons_ms"][set_name]
  by_method = out["tables"][set_name]["average"]
  fig, ax = plt.subplots(figsize=(6, 4))
  for name, m in by_method.items():
    if name.startswith("stylepred_n"):
      continue                                            # the N sweep has its own plot
    ax.plot(hms, m["mean"], marker="o", label=out["display"].get(name, name))
    if m["ci95"][0][0] is not None:
      ax.fill_between(hms, [c[0] for c in m["ci95"]], [c[1] for c in m["ci95"]], alpha=0.15)
  ax.set_xlabel("horizon (ms)")
  ax.set_ylabel(f"Euler-angle error ({out['unit']}, log scale)")
  ax.set_yscale("log")
  ax.set_title(f"{out['dataset']} ({set_name}), mean and 95% cluster CI")
  ax.legend(fontsize=8)
  fig.tight_layout()
  io_util.atomic_savefig(fig, os.path.join(workdir, "compare.png"), dpi=120)
  plt.close(fig)
  sweep = {int(n[len("stylepred_n"):]): n for n in by_method if n.startswith("stylepred_n")}
  if sweep and "stylepred" in by_method:
    sweep.setdefault(out["default_num_cond"], "stylepred")
  ns = sorted(sweep)
  if ns:
    fig, ax = plt.subplots(figsize=(6, 4))
    for i, h in enumerate(hms):
      ax.plot(ns, [by_method[sweep[n]]["mean"][i] for n in ns], marker="o", label=f"{h} ms")
    ax.set_xlabel("N (conditioning frames)")
    ax.set_ylabel(f"Euler-angle error ({out['unit']})")
    ax.set_title(f"N sweep, {out['dataset']} ({set_name})")
    ax.legend(fontsize=8)
    fig.tight_layout()
    io_util.atomic_savefig(fig, os.path.join(workdir, "nsweep.png"), dpi=120)
    plt.close(fig)
