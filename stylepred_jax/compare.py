"""Several methods under one protocol, over training seeds: one table, paired differences, plots.

Each trained method trains once per seed in WORKDIR/<method>/seed<k> (resuming
by itself; a finished run is only re-scored) with the config plus its preset's
overrides (`stylepred_jax.presets`); a method without parameters (or with
released weights) runs once in WORKDIR/<method>. With `budget_frames`, every
trained method gets the same number of predicted training frames (batch x K x
steps). All runs score the same windows (checked by fingerprint).
`compare` writes WORKDIR/compare.{json,md,csv} with

  tables[set][label][method] = {mean, ci95, n, n_clusters, n_seeds, seed_sd, seed_means, npss}
  paired[set][label]["A - B"] = {mean, ci95, p, p_holm, significant, share_a_lower, ...}

the intervals covering training-seed and test-unit variation
(`metrics.seed_summary`, `metrics.seed_paired_summary`; docs/protocols.md),
`significant` after Holm's correction over the pairs x horizons of one set
and label, and, with matplotlib (`viz` extra), compare.png and nsweep.png.
"""
from __future__ import annotations

import io
import itertools
import math
import os
import time

import ml_collections
import numpy as np
from absl import logging

from stylepred_jax import io_util, metrics
from stylepred_jax.errors import DataFileError
from stylepred_jax.evaluation import report
from stylepred_jax.experiment import train_and_evaluate
from stylepred_jax.models import is_trainable
from stylepred_jax.plugins import load_imports
from stylepred_jax.presets import DISPLAY, check_presets, preset_config


def budget_steps(cfg, budget_frames: int) -> int:
  return max(1, math.ceil(budget_frames / (int(cfg.train.batch_size) * int(cfg.train.unroll))))


def method_runs(config, workdir: str, name: str, budget_frames: int, seeds: tuple[int, ...]):
  """(seed, config, workdir) of each run of method `name`: one per training seed in
  WORKDIR/<name>/seed<k>; a method without parameters runs once, in WORKDIR/<name>."""
  cfg = preset_config(config, name)
  if budget_frames and is_trainable(cfg.model):
    with cfg.unlocked():
      cfg.train.num_steps = budget_steps(cfg, budget_frames)
      cfg.train.steps_per_epoch = 0
  if not is_trainable(cfg.model) or released(cfg):
    return [(int(cfg.seed), cfg, os.path.join(workdir, name))]
  out = []
  for k in seeds:
    c = ml_collections.ConfigDict(cfg.to_dict())
    c.seed = int(k)
    out.append((int(k), c, os.path.join(workdir, name, f"seed{int(k)}")))
  return out


def released(cfg) -> bool:
  block = cfg.model.get(cfg.model.name)
  return bool(block is not None and hasattr(block, "get") and block.get("weights", ""))


def compare(config, workdir: str, methods: list[str], budget_frames: int = 0,
            pairs: list[tuple[str, str]] | None = None, seeds: tuple[int, ...] | None = None) -> dict:
  load_imports(config)
  check_presets(methods, config)
  seeds = tuple(seeds) if seeds else (int(config.seed),)
  runs = {name: method_runs(config, workdir, name, budget_frames, seeds) for name in methods}
  results = {}
  order = sorted(((i, name, run) for name in methods for i, run in enumerate(runs[name])),
                 key=lambda x: x[0])           # seed by seed: a stopped compare leaves whole seeds
  for _, name, (k, cfg, sub) in order:
    logging.info("=== %s (model %s), seed %d ===", name, cfg.model.name, k)
    t = time.time()
    results[(name, k)] = (train_and_evaluate(cfg, sub), time.time() - t)
  return summarize_runs(config, workdir, methods, runs, results, budget_frames, pairs)


def summarize_existing(config, workdir: str, methods: list[str], budget_frames: int = 0,
                       pairs: list[tuple[str, str]] | None = None,
                       seeds: tuple[int, ...] | None = None) -> dict:
  """compare.{json,md,csv} from the runs already scored (`eval/results.json`), training nothing.

  A run without results (a seed still training, or never started) is left out and
  listed in `missing_runs` (and logged); a method with no scored run at all is an error.
  """
  load_imports(config)
  check_presets(methods, config)
  seeds = tuple(seeds) if seeds else (int(config.seed),)
  runs, results, missing = {}, {}, []
  for name in methods:
    runs[name] = []
    for k, cfg, sub in method_runs(config, workdir, name, budget_frames, seeds):
      path = os.path.join(sub, "eval", "results.json")
      if not os.path.exists(path):
        missing.append({"method": name, "seed": k, "workdir": sub})
        logging.warning("%s seed %d: no %s; left out of the summary", name, k, path)
        continue
      runs[name].append((k, cfg, sub))
      results[(name, k)] = (io_util.read_json(path), 0.0)
    if not runs[name]:
      raise DataFileError(f"{name}: no scored run under {os.path.join(workdir, name)}")
  out = summarize_runs(config, workdir, methods, runs, results, budget_frames, pairs)
  out["missing_runs"] = missing
  io_util.atomic_write_json(os.path.join(workdir, "compare.json"), out)
  return out


def _run_budget(cfg, sub: str, res: dict, wall: float) -> dict:
  if not is_trainable(cfg.model) or released(cfg):
    return {"steps": 0, "frames": 0, "train_seconds": 0.0, "wall_seconds_this_call": wall}
  tt = io_util.read_json(os.path.join(sub, "train_time.json"))
  t = cfg.train
  return {"steps": int(t.num_steps), "batch": int(t.batch_size), "unroll": int(t.unroll),
          "frames": int(t.num_steps) * int(t.batch_size) * int(t.unroll),
          "train_seconds": tt["seconds"], "checkpoint": res["checkpoint"],
          "wall_seconds_this_call": wall,
          # Older records name the machine only (before 2026-12-22).
          "numerics": tt.get("numerics") or ([tt["machine"]] if "machine" in tt else [])}


def _collect(methods, runs, results):
  """Per set: horizons, fps, labels, clusters, label names and each method's (R, S, T) errors."""
  sets: dict[str, dict] = {}
  for name in methods:
    per_seed: dict[str, list] = {}
    for k, cfg, sub in runs[name]:
      res, _ = results[(name, k)]
      errs = report.load_errors(sub)
      key = cfg.model.name
      for set_name, s in res["sets"].items():
        if key not in s["labels"]["average"]:
          continue                                  # e.g. siMLPe on an Euler set
        d = sets.setdefault(set_name, {"fps": s["fps"], "horizons_ms": s["horizons_ms"],
                                       "fingerprint": s["fingerprint"], "unit": s.get("unit", report.UNIT),
                                       "metric": s.get("metric", "euler"), "errors": {}, "npss": {},
                                       "labels": errs[f"{set_name}/labels"],
                                       "clusters": errs[f"{set_name}/clusters"],
                                       "label_names": [l for l in s["labels"] if l != "average"]})
        if d["fingerprint"] != s["fingerprint"]:
          raise RuntimeError(f"{name} (seed {k}): set {set_name} scored other windows than the first "
                             f"method (fingerprint {s['fingerprint']} vs {d['fingerprint']}); not comparable")
        per_seed.setdefault(set_name, []).append(errs[f"{set_name}/{key}"])
        for lab, by_method in s["labels"].items():
          d["npss"].setdefault((name, lab), []).append(by_method[key].get("npss"))
    for set_name, lst in per_seed.items():
      sets[set_name]["errors"][name] = np.stack(lst)
  return sets


def _label_masks(d):
  labs = d["labels"]
  ids = list(np.unique(labs))
  return [(d["label_names"][i], labs == li) for i, li in enumerate(ids)] + [("average", None)]


def summarize_runs(config, workdir, methods, runs, results, budget_frames=0, pairs=None) -> dict:
  """compare.{json,md,csv}: seed-aware summaries and Holm-corrected paired differences."""
  sets = _collect(methods, runs, results)
  budget = {name: {f"seed{k}": _run_budget(cfg, sub, *results[(name, k)]) for k, cfg, sub in runs[name]}
            for name in methods}
  pairs = pairs or list(itertools.combinations(methods, 2))
  tables, paired, horizons, units, seeds_by_method = {}, {}, {}, {}, {}
  for set_name, d in sets.items():
    frames = metrics.horizon_frames(d["fps"], d["horizons_ms"])
    horizons[set_name], units[set_name] = d["horizons_ms"], d["unit"]
    for lab, sel in _label_masks(d):
      pick = (lambda e: e) if sel is None else (lambda e, sel=sel: e[:, sel])
      clus = d["clusters"] if sel is None else d["clusters"][sel]
      for name, e in d["errors"].items():
        summ = metrics.seed_summary(pick(e), frames, clus)
        vals = [v for v in d["npss"].get((name, lab), []) if v is not None]
        summ["npss"] = float(np.mean(vals)) if vals else None
        tables.setdefault(set_name, {}).setdefault(lab, {})[name] = summ
        seeds_by_method[name] = int(e.shape[0])
      fam = {}
      for a, b in pairs:
        if a in d["errors"] and b in d["errors"]:
          fam[f"{a} - {b}"] = metrics.seed_paired_summary(pick(d["errors"][a]), pick(d["errors"][b]),
                                                          frames, clus)
      adj = metrics.holm([m["p"] if m["p"] is not None else [None] * len(frames) for m in fam.values()])
      for (key, m), row in zip(fam.items(), np.atleast_2d(adj) if fam else []):
        m["p_holm"] = [None if np.isnan(x) else float(x) for x in row]
        m["significant"] = [bool(x is not None and x < 0.05) for x in m["p_holm"]]
      paired.setdefault(set_name, {})[lab] = fam
  out = {"dataset": config.data.name, "protocol": config.eval.protocol, "units": units,
         "unit": report.UNIT, "horizons_ms": horizons, "methods": methods,
         "display": {m: DISPLAY.get(m, m) for m in methods}, "n_seeds": seeds_by_method,
         "interval": "95% t-interval over test units and training seeds (docs/protocols.md)",
         "correction": "Holm over pairs x horizons within each set and label",
         "budget_frames": int(budget_frames), "budget": budget, "tables": tables, "paired": paired,
         "default_num_cond": int(config.model.num_cond)}
  io_util.atomic_write_json(os.path.join(workdir, "compare.json"), out)
  io_util.atomic_write_text(os.path.join(workdir, "compare.md"), compare_markdown(out))
  io_util.atomic_write_text(os.path.join(workdir, "compare.csv"), compare_csv(out))
  _plots(out, workdir)
  return out


def _cell(m, i) -> str:
  """`mean ± seed sd [lo, hi]` (the sd only with several seeds)."""
  mean, (lo, hi) = m["mean"][i], m["ci95"][i]
  sd = m.get("seed_sd")
  txt = f"{mean:.3f}" + (f" ± {sd[i]:.3f}" if sd else "")
  return txt + (f" [{lo:.3f}, {hi:.3f}]" if lo is not None else " [n/a: 1 unit]")


def compare_markdown(out: dict) -> str:
  lines = []
  for set_name, by_label in out["tables"].items():
    hms = out["horizons_ms"][set_name]
    unit = out.get("units", {}).get(set_name, out["unit"])
    what = "MPJPE" if unit == "mm" else "Euler-angle error"
    lines += [f"## {out['dataset']}: {set_name}", "",
              f"{what} ({unit}): mean over seeds ± sd over seeds [95% t-interval over test units "
              f"and seeds]; `units` independent clips or sequences, `seeds` training seeds.", "",
              "| label | method | " + " | ".join(f"{h} ms" for h in hms) + " | NPSS | n / units | seeds |",
              "|---" * (len(hms) + 5) + "|"]
    labels = [l for l in by_label if l != "average"] + ["average"]
    for lab in labels:
      for name, m in by_label[lab].items():
        lab_txt = f"**{lab}**" if lab == "average" else lab
        npss = f"{m['npss']:.3f}" if m.get("npss") is not None else "n/a"
        lines.append(f"| {lab_txt} | {out['display'].get(name, name)} | "
                     + " | ".join(_cell(m, i) for i in range(len(hms)))
                     + f" | {npss} | {m['n']} / {m['n_clusters']} | {m.get('n_seeds', 1)} |")
    fam = out["paired"].get(set_name, {}).get("average", {})
    lines += ["", f"Paired differences A - B on the same windows (average over labels), {unit}: mean "
              f"[95% interval]; share of seed pairs with A lower in parentheses. **Bold**: Holm-adjusted "
              f"p < 0.05 over the {len(fam)} pairs x {len(hms)} horizons of this table "
              f"(negative: A has the lower error).", "",
              "| A - B | " + " | ".join(f"{h} ms" for h in hms) + " | units | seeds |",
              "|---" * (len(hms) + 3) + "|"]
    for pair, m in fam.items():
      cells = []
      for i in range(len(hms)):
        lo, hi = m["ci95"][i]
        c = (f"{m['mean'][i]:+.3f} [{lo:+.3f}, {hi:+.3f}]" if lo is not None
             else f"{m['mean'][i]:+.3f} [n/a]") + f" ({m['share_a_lower'][i]:.2f})"
        cells.append(f"**{c}**" if m.get("significant", [False] * len(hms))[i] else c)
      a, b = pair.split(" - ")
      lines.append(f"| {out['display'].get(a, a)} - {out['display'].get(b, b)} | " + " | ".join(cells)
                   + f" | {m['n_clusters']} | {m['n_seeds'][0]}, {m['n_seeds'][1]} |")
    lines.append("")
  if out.get("budget"):
    lines += ["Budget per method (each seed): steps x batch x K = predicted training frames; "
              "training wall time, mean over seeds.", "",
              "| method | steps | batch | K | frames | seeds | training |", "|---|---|---|---|---|---|---|"]
    for name, by_seed in out["budget"].items():
      bs = [b for b in by_seed.values() if b.get("frames")]
      if bs:
        b = bs[0]
        lines.append(f"| {out['display'].get(name, name)} | {b['steps']} | {b['batch']} | {b['unroll']} "
                     f"| {b['frames']} | {len(bs)} | "
                     f"{np.mean([x['train_seconds'] for x in bs]) / 60:.1f} min |")
    lines += ["", *_numerics_lines(out), ""]
  return "\n".join(lines)


def _numerics_lines(out: dict) -> list[str]:
  """Which machine, jax and XLA flags trained which runs (`host.numerics()`): a re-run gives
  the same bits only under the same ones."""
  where: dict[str, list[str]] = {}
  for name, by_seed in out["budget"].items():
    for seed, b in by_seed.items():
      for n in b.get("numerics") or ([] if not b.get("frames") else ["not recorded"]):
        where.setdefault(n, []).append(f"{out['display'].get(name, name)} {seed}")
  if not where:
    return []
  lines = ["Trained under (machine; jax; XLA flags). A re-run reproduces these numbers bit for bit "
           "only under the same; elsewhere it is one more training seed (docs/results.md):", ""]
  for n, who in where.items():
    lines.append(f"- `{n}`: " + ("every trained run" if len(where) == 1 else ", ".join(who)))
  return lines


def compare_csv(out: dict) -> str:
  buf = io.StringIO()
  buf.write("# unit per set in column 'unit'; mean over training seeds, seed_sd = sd over seeds; "
            "ci = 95% t-interval over test units and seeds\n")
  buf.write("set,unit,label,method,horizon_ms,mean,seed_sd,ci_low,ci_high,n,n_clusters,n_seeds\n")
  for set_name, by_label in out["tables"].items():
    unit = out.get("units", {}).get(set_name, out["unit"])
    for lab, by_method in by_label.items():
      for name, m in by_method.items():
        for i, h in enumerate(out["horizons_ms"][set_name]):
          lo, hi = (("" if v is None else f"{v:.6f}") for v in m["ci95"][i])
          sd = "" if not m.get("seed_sd") else f"{m['seed_sd'][i]:.6f}"
          buf.write(f"{set_name},{unit},{lab},{name},{h},{m['mean'][i]:.6f},{sd},{lo},{hi},{m['n']},"
                    f"{m['n_clusters']},{m.get('n_seeds', 1)}\n")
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
  unit = out.get("units", {}).get(set_name, out["unit"])
  ax.set_ylabel(f"{'MPJPE' if unit == 'mm' else 'Euler-angle error'} ({unit}, log scale)")
  ax.set_yscale("log")
  ax.set_title(f"{out['dataset']} ({set_name}), mean over seeds and 95% interval")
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
