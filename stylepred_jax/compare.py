"""Combined comparison of several methods (library side of experiments.compare).

Each method trains in WORKDIR/<method> (resuming by itself) with the same
config and step budget plus its own overrides (`stylepred_jax.methods`);
`compare` writes WORKDIR/compare.{json,md} and, with matplotlib (`viz`
extra), compare.png (error vs horizon) and nsweep.png (paper Fig. 2).
"""
from __future__ import annotations

import json
import os

from absl import logging

from stylepred_jax.methods import method_config
from stylepred_jax.trainer import train_and_evaluate


def method_tables(res: dict, model_name: str) -> dict[str, dict[str, dict]]:
  """{protocol: {label or "average": summary}} of one method from its evaluation output."""
  if "protocols" in res:                                  # stylized: styles8 / styles256
    return {p: {**r["per_label"][model_name], "average": r["methods"][model_name]}
            for p, r in res["protocols"].items()}
  if "methods" in res:                                    # synthetic: results.json
    return {"test": {**res["per_label"][model_name], "average": res["methods"][model_name]}}
  return {p: dict(r["methods"][model_name]) for p, r in res.items()}   # h36m: srnn8 / srnn256


def compare(config, workdir: str, methods: list[str]) -> dict:
  tables, horizons = {}, None
  for name in methods:
    cfg = method_config(config, name)
    logging.info("=== %s (model %s) ===", name, cfg.model.name)
    res = train_and_evaluate(cfg, os.path.join(workdir, name))
    key = "zero_velocity" if cfg.model.name == "zero_velocity" else cfg.model.name
    for proto, rows in method_tables(res, key).items():
      tables.setdefault(proto, {})[name] = rows
    horizons = _horizons(res)
  out = {"dataset": config.data.name, "horizons_ms": horizons, "methods": methods, "tables": tables,
         "default_num_cond": int(config.model.num_cond)}
  with open(os.path.join(workdir, "compare.json"), "w") as f:
    json.dump(out, f, indent=1)
  with open(os.path.join(workdir, "compare.md"), "w") as f:
    f.write(compare_markdown(out))
  _plots(out, workdir)
  return out


def _horizons(res: dict) -> list[int]:
  if "horizons_ms" in res:
    return res["horizons_ms"]
  return next(iter(res.values()))["horizons_ms"]


def compare_markdown(out: dict) -> str:
  hms = out["horizons_ms"]
  lines = []
  for proto, by_method in out["tables"].items():
    lines += [f"## {out['dataset']} — {proto}", "",
              "| label | method | " + " | ".join(f"{h} ms" for h in hms) + " | n |",
              "|---" * (len(hms) + 3) + "|"]
    labels = list(next(iter(by_method.values())))
    for lab in labels:
      for name, rows in by_method.items():
        m = rows[lab]
        cells = [f"{m['mean'][i]:.3f} [{m['ci95'][i][0]:.3f}, {m['ci95'][i][1]:.3f}]"
                 for i in range(len(hms))]
        lab_txt = f"**{lab}**" if lab == "average" else lab
        lines.append(f"| {lab_txt} | {name} | " + " | ".join(cells) + f" | {m['n']} |")
    lines.append("")
  return "\n".join(lines)


def _plots(out: dict, workdir: str) -> None:
  try:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
  except ImportError:
    logging.warning("matplotlib not installed (pip install -e '.[viz]'): no plots")
    return
  hms = out["horizons_ms"]
  proto = list(out["tables"])[-1]
  by_method = out["tables"][proto]
  fig, ax = plt.subplots(figsize=(6, 4))
  for name, rows in by_method.items():
    if name.startswith("stylepred_n"):
      continue                                            # the N sweep has its own plot
    m = rows.get("average") or _mean_rows(rows)
    ax.plot(hms, m["mean"], marker="o", label=name)
    if "ci95" in m:
      ax.fill_between(hms, [c[0] for c in m["ci95"]], [c[1] for c in m["ci95"]], alpha=0.15)
  ax.set_xlabel("horizon (ms)")
  ax.set_ylabel("Euler-angle error (log scale)")
  ax.set_yscale("log")
  ax.set_title(f"{out['dataset']} ({proto}), mean and 95% CI")
  ax.legend(fontsize=8)
  fig.tight_layout()
  fig.savefig(os.path.join(workdir, "compare.png"), dpi=120)
  plt.close(fig)
  sweep = {int(n[len("stylepred_n"):]): n for n in by_method if n.startswith("stylepred_n")}
  if sweep and "stylepred" in by_method:
    sweep.setdefault(out.get("default_num_cond", 5), "stylepred")
  ns = sorted(sweep)
  if ns:
    fig, ax = plt.subplots(figsize=(6, 4))
    for i, h in enumerate(hms):
      vals = [(by_method[sweep[n]].get("average") or _mean_rows(by_method[sweep[n]]))["mean"][i]
              for n in ns]
      ax.plot(ns, vals, marker="o", label=f"{h} ms")
    ax.set_xlabel("N (conditioning frames)")
    ax.set_ylabel("Euler-angle error")
    ax.set_title(f"N sweep, {out['dataset']} ({proto})")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(os.path.join(workdir, "nsweep.png"), dpi=120)
    plt.close(fig)


def _mean_rows(rows: dict) -> dict:
  import numpy as np
  return {"mean": np.mean([r["mean"] for r in rows.values()], axis=0).tolist()}
