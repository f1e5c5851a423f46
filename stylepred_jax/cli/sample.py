"""Several futures per test window from the GMM latent: accuracy, diversity, NPSS, a fan plot.

  stylepred-sample --config=configs/synthetic.py --workdir=DIR \
      [--num_samples=10] [--windows_per_label=4] [--weight_temperature=1] [--sigma_temperature=1]

Writes DIR/samples/samples.npz (raw futures, (S, B, T, D)), samples.json
(best-of-S and mean-of-S Euler error at each horizon with 95 % t-intervals over
clips, APD diversity in Euler radians, NPSS of the samples, and the
same for the deterministic mixture-mean prediction) and, with matplotlib,
fan.png (the futures of one joint angle). docs/sampling.md says what the
numbers mean and what the deterministic prediction trades against samples.
"""
import os

import jax
import numpy as np
from absl import flags, logging

from stylepred_jax.cli._common import FLAGS, define_config, run_main
from stylepred_jax import io_util, metrics, sample
from stylepred_jax.evaluation.labelled import window_set as labelled_window_set
from stylepred_jax.experiment import setup
from stylepred_jax.predictor import load

_CONFIG = define_config()
_N = flags.DEFINE_integer("num_samples", 10, "Futures per window.")
_W = flags.DEFINE_integer("windows_per_label", 4, "Test windows per label.")
_TW = flags.DEFINE_float("weight_temperature", 1.0, "Temperature on the GMM weights.")
_TS = flags.DEFINE_float("sigma_temperature", 1.0, "Factor on the GMM sigma.")
_SEED = flags.DEFINE_integer("seed", 0, "Sampling seed.")


def _body():
  c = _CONFIG.value
  wd = FLAGS.workdir
  p = load(wd)
  exp = setup(c, wd)
  e = c.eval
  ws = labelled_window_set(exp.dataset, "test", _W.value, int(e.past), int(e.horizon), int(e.seed),
                           bool(e.wrap_euler))
  seeds = p.norm.normalize(ws.windows[:, :ws.past])
  s = np.asarray(sample.sample_futures(p.model, p.params, seeds, ws.horizon, _N.value,
                                       jax.random.PRNGKey(_SEED.value), _TW.value, _TS.value))
  raw = p.norm.denormalize(s)                                     # (S, B, T, D)
  gt = p.norm.denormalize(p.norm.normalize(ws.windows[:, ws.past:]))
  mean_pred = p.predict(ws.windows[:, :ws.past], ws.horizon)
  hms, frames = metrics.scored_horizons(ws.fps, ws.horizon)
  frames = list(frames)
  err = np.stack([np.asarray(metrics.euler_error(r, gt, p.layout, ws.wrap_euler)) for r in raw])
  mean_err = np.asarray(metrics.euler_error(mean_pred, gt, p.layout, ws.wrap_euler))
  e_gt = np.asarray(metrics.to_euler(gt, p.layout))
  e_s = np.stack([np.asarray(metrics.to_euler(r, p.layout)) for r in raw])      # (S, B, T, E)
  e_det = np.asarray(metrics.to_euler(mean_pred, p.layout))
  # Diversity in the metric's own space: Euler angles of the scored joints (radians), the L2
  # distance between two whole futures (wrap-aware where the set's angles wrap), averaged over
  # sample pairs and windows.
  apd = float(sample.apd(e_s, wrap=ws.wrap_euler).mean())
  # As the evaluation does: NPSS over the first second, on angles unwrapped over time where they wrap.
  k = metrics.npss_frames(ws.fps, ws.horizon)
  e_gt, e_s, e_det = (np.asarray(a, np.float64)[..., :k, :] for a in (e_gt, e_s, e_det))
  if ws.wrap_euler:
    e_gt, e_s, e_det = (np.unwrap(a, axis=-2) for a in (e_gt, e_s, e_det))
  summ = lambda e: metrics.summarize(e, frames, ws.clusters, int(c.eval.seed))
  res = {"num_samples": _N.value, "windows": int(len(gt)), "horizons_ms": hms, "unit": "radians",
         "n_clusters": int(len(np.unique(ws.clusters))),
         "weight_temperature": _TW.value, "sigma_temperature": _TS.value,
         "best_of_s": summ(err.min(0)), "mean_of_s": summ(err.mean(0)),
         "deterministic": summ(mean_err),
         "apd_diversity_rad": apd,
         "npss_samples": float(np.mean([metrics.npss(e, e_gt) for e in e_s])),
         "npss_deterministic": metrics.npss(e_det, e_gt)}
  out = os.path.join(wd, "samples")
  io_util.atomic_savez(os.path.join(out, "samples.npz"), samples=raw.astype(np.float32),
                       ground_truth=gt.astype(np.float32), past=ws.windows[:, :ws.past],
                       labels=ws.labels)
  io_util.atomic_write_json(os.path.join(out, "samples.json"), res)
  # The fan plot's data: one exp-map component of window 0 over time.
  col = p.layout.rot_columns[p.layout.scored_joints[0]][0]
  t_past = np.arange(-ws.past + 1, 1)
  t_fut = np.arange(1, ws.horizon + 1)
  n_s = len(raw)
  rows = [",".join([str(t), f"{v:.6f}", "", ""] + [""] * n_s)
          for t, v in zip(t_past, ws.windows[0, :ws.past, col])]
  rows += [",".join([str(t), "", f"{gt[0, i, col]:.6f}", f"{mean_pred[0, i, col]:.6f}"]
                    + [f"{raw[k, 0, i, col]:.6f}" for k in range(n_s)]) for i, t in enumerate(t_fut)]
  io_util.atomic_write_text(
      os.path.join(out, "fan.csv"),
      f"# window 0 ({ws.label_names[ws.labels[0]]}), frame column {col} (an exp-map component, radians)\n"
      + ",".join(["frame", "past", "ground_truth", "deterministic"] + [f"sample_{k}" for k in range(n_s)])
      + "\n" + "\n".join(rows) + "\n")
  try:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.plot(t_past, ws.windows[0, :ws.past, col], "k-", label="past")
    ax.plot(t_fut, gt[0, :, col], "k:", label="ground truth")
    for k in range(len(raw)):
      ax.plot(t_fut, raw[k, 0, :, col], "-", color="tab:blue", alpha=0.35, lw=1)
    ax.plot(t_fut, mean_pred[0, :, col], "-", color="tab:red", label="deterministic (mixture mean)")
    ax.set_xlabel("frame")
    ax.set_ylabel(f"exp-map component, joint {p.layout.joint_names[p.layout.scored_joints[0]]}")
    ax.set_title(f"{len(raw)} sampled futures ({ws.label_names[ws.labels[0]]})")
    ax.legend(fontsize=7)
    fig.tight_layout()
    io_util.atomic_savefig(fig, os.path.join(out, "fan.png"), dpi=120)
    plt.close(fig)
  except ImportError:
    logging.warning("matplotlib not installed: no fan.png")
  logging.info("wrote %s/samples.{json,npz}, fan.csv", out)
  print(_table(res))


def _table(res: dict) -> str:
  """The summary as one markdown table (radians; best-of-S, mean-of-S, deterministic)."""
  hms = res["horizons_ms"]
  cell = lambda s, i: (f"{s['mean'][i]:.3f}" + (f" [{s['ci95'][i][0]:.3f}, {s['ci95'][i][1]:.3f}]"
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


def main() -> None:
  run_main(_body)


if __name__ == "__main__":
  main()
