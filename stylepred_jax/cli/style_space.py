"""The style space (paper Fig. 4): t-SNE of F_s on test windows, silhouette and k-NN accuracy.

  stylepred-style-space --config=configs/stylized_walk.py:cpu --config.data.root=... \
      --workdir=DIR [--other=DIR_FC_GAUSS] [--windows_per_label=64]

Writes DIR/style_space.json (per model: silhouette and grouped-CV k-NN
accuracy on F_s itself) and, with matplotlib, DIR/style_space.png (the 2-D
t-SNE coloured by style; two panels with --other, e.g. the FC + Gaussian
ablation), and DIR/style_space.csv (the embedding, to re-plot).
"""
import io
import os

from absl import flags, logging

from stylepred_jax.cli._common import FLAGS, define_config, run_main
from stylepred_jax import io_util, style_space
from stylepred_jax.evaluation.labelled import window_set as labelled_window_set
from stylepred_jax.experiment import setup
from stylepred_jax.predictor import load

_CONFIG = define_config()
_OTHER = flags.DEFINE_string("other", None, "A second workdir (e.g. the FC + Gaussian ablation).")
_W = flags.DEFINE_integer("windows_per_label", 64, "Test windows per style.")


def _body():
  c = _CONFIG.value
  e = c.eval
  ws = labelled_window_set(setup(c).dataset, "test", _W.value, int(e.past), int(e.horizon),
                           int(e.seed), bool(e.wrap_euler))
  dirs = {"this": FLAGS.workdir} | ({"other": _OTHER.value} if _OTHER.value else {})
  out, emb, per = {}, {}, {}
  for key, d in dirs.items():
    p = load(d)
    name = f"{p.config.model.name} ({p.config.model.encoder} + {p.config.model.latent})"
    f = style_space.style_features(p, ws.windows[:, :ws.past])
    summ, per[name] = style_space.separation(f, ws.labels, ws.clusters)
    out[name] = {"workdir": d, **summ}
    emb[name] = style_space.tsne(f)
  res = {"windows_per_label": _W.value, "labels": list(ws.label_names), "models": out}
  if len(per) == 2:
    (a, pa), (b, pb) = per.items()
    res["paired"] = {f"{a} - {b}": style_space.paired(pa, pb, ws.clusters)}
  io_util.atomic_write_json(os.path.join(FLAGS.workdir, "style_space.json"), res)
  buf = io.StringIO()
  buf.write("model,label,x,y\n")
  for name, e in emb.items():
    for (x, y), l in zip(e, ws.labels):
      buf.write(f"\"{name}\",{ws.label_names[l]},{x:.5f},{y:.5f}\n")
  io_util.atomic_write_text(os.path.join(FLAGS.workdir, "style_space.csv"), buf.getvalue())
  try:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, len(emb), figsize=(5 * len(emb), 4.5), squeeze=False)
    for ax, (name, e) in zip(axes[0], emb.items()):
      for li, lab in enumerate(ws.label_names):
        sel = ws.labels == li
        ax.scatter(e[sel, 0], e[sel, 1], s=6, label=lab)
      r = out[name]
      ax.set_title(f"{name}\nsilhouette {r['silhouette']:.2f}, k-NN {r['knn_accuracy']:.2f}", fontsize=9)
      ax.set_xticks([]), ax.set_yticks([])
    axes[0][0].legend(fontsize=7, markerscale=2)
    fig.tight_layout()
    io_util.atomic_savefig(fig, os.path.join(FLAGS.workdir, "style_space.png"), dpi=120)
    plt.close(fig)
  except ImportError:
    logging.warning("matplotlib not installed: no style_space.png")
  print(res)


def main() -> None:
  run_main(_body)


if __name__ == "__main__":
  main()
