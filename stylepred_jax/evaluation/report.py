"""The one writer of evaluation results: JSON (the schema), markdown and CSV.

Schema (`eval/results.json`):

  {"protocol", "dataset", "split", "unit": "radians", "methods": [...],
   "checkpoint": {...}, "missing_files": [...],
   "sets": {set: {"horizons_ms", "fingerprint", "missing", "metric", "unit" (radians | mm),
                  "labels": {label or "average": {method: summary}}}}}

Per-window errors for paired comparisons go to `eval/errors.npz` beside it.
"""
from __future__ import annotations

import io
import os
from typing import Mapping

import numpy as np

from stylepred_jax import io_util

UNIT = "radians"


def _cell(m: Mapping, i: int) -> str:
  mean, (lo, hi) = m["mean"][i], m["ci95"][i]
  if mean is None:
    return "n/a"
  if lo is None or hi is None:
    return f"{mean:.3f} [n/a: 1 unit]"
  return f"{mean:.3f} [{lo:.3f}, {hi:.3f}]"


def set_markdown(name: str, s: Mapping, title: str = "") -> str:
  hms = s["horizons_ms"]
  labels = [l for l in s["labels"] if l != "average"] + ["average"]
  unit = s.get("unit", UNIT)
  what = "MPJPE (3D joint error)" if unit == "mm" else "Euler-angle error"
  npss = (f"NPSS over the first {s.get('npss_ms', 1000)} ms of the predicted future (lower is "
          f"better)" if unit != "mm" else "NPSS n/a (positions)")
  lines = [f"### {title or name}", "",
           f"{what} ({unit}), mean [95% t-interval over the n_clusters independent clips or "
           f"sequences]; {npss}; n windows.", "",
           "| label | method | " + " | ".join(f"{h} ms" for h in hms) + " | NPSS | n | n_clusters |",
           "|---" * (len(hms) + 5) + "|"]
  for lab in labels:
    for method, m in s["labels"].get(lab, {}).items():
      lab_txt = f"**{lab}**" if lab == "average" else lab
      npss = f"{m['npss']:.3f}" if m.get("npss") is not None else "n/a"
      lines.append(f"| {lab_txt} | {method} | " + " | ".join(_cell(m, i) for i in range(len(hms)))
                   + f" | {npss} | {m['n']} | {m['n_clusters']} |")
  if s.get("missing"):
    lines += ["", "Not evaluated (files missing): " + ", ".join(x["action"] for x in s["missing"])]
  return "\n".join(lines) + "\n"


def results_markdown(res: Mapping) -> str:
  head = [f"## `{res['dataset']}`, protocol `{res['protocol']}`, {res['split']} split", ""]
  ck = res.get("checkpoint")
  if ck:
    head += [f"Scored checkpoint: step {ck.get('step')} (selected by {ck.get('selected_by')}).", ""]
  return "\n".join(head) + "\n".join(set_markdown(k, s) for k, s in res["sets"].items())


def results_rows(res: Mapping):
  for name, s in res["sets"].items():
    for lab, by_method in s["labels"].items():
      for method, m in by_method.items():
        for i, h in enumerate(s["horizons_ms"]):
          yield (name, lab, method, h, m["mean"][i], m["ci95"][i][0], m["ci95"][i][1], m["n"],
                 m["n_clusters"])


def results_csv(res: Mapping) -> str:
  buf = io.StringIO()
  units = {k: s.get("unit", UNIT) for k, s in res["sets"].items()}
  buf.write("# error per set in its unit: " + ", ".join(f"{k} {u}" for k, u in units.items())
            + " (radians: Euler-angle error; mm: MPJPE); ci = 95% t-interval over independent units\n")
  buf.write("set,label,method,horizon_ms,mean,ci_low,ci_high,n,n_clusters\n")
  for row in results_rows(res):
    buf.write(",".join("" if v is None else (f"{v:.6f}" if isinstance(v, float) else str(v))
                       for v in row) + "\n")
  return buf.getvalue()


def write_results(res: Mapping, arrays: Mapping[str, np.ndarray], workdir: str,
                  stem: str = "results") -> dict[str, str]:
  """eval/{stem}.json, .md, .csv and eval/errors.npz, each written atomically."""
  d = os.path.join(workdir, "eval")
  paths = {"json": os.path.join(d, f"{stem}.json"), "md": os.path.join(d, f"{stem}.md"),
           "csv": os.path.join(d, f"{stem}.csv"), "errors": os.path.join(d, "errors.npz")}
  io_util.atomic_savez(paths["errors"], **arrays)
  io_util.atomic_write_text(paths["csv"], results_csv(res))
  io_util.atomic_write_text(paths["md"], results_markdown(res))
  io_util.atomic_write_json(paths["json"], res)
  return paths


def load_errors(workdir: str) -> dict[str, np.ndarray]:
  with np.load(os.path.join(workdir, "eval", "errors.npz"), allow_pickle=False) as z:
    return {k: z[k] for k in z.files}
