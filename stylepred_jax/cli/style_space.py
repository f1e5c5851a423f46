"""The style space (paper Fig. 4): t-SNE of F_s on test windows, silhouette and k-NN accuracy.

  stylepred-style-space --config=configs/stylized_walk.py:cpu --config.data.root=... \
      --workdir=DIR [--other=DIR_FC_GAUSS] [--windows_per_label=64]
  stylepred-style-space ... --workdir=OUT --pair=A0:B0 --pair=A1:B1 ...   # over training seeds

Writes DIR/style_space.json (per model: silhouette and grouped-CV k-NN
accuracy on F_s itself) and, with matplotlib, DIR/style_space.png (the 2-D
t-SNE coloured by style; two panels with --other, e.g. the FC + Gaussian
ablation), and DIR/style_space.csv (the embedding, to re-plot). With --pair
(one A:B pair of workdirs per training seed, e.g. a compare's
stylepred/seed<k>:stylepred_fc_gauss/seed<k>), OUT/style_space.json holds
each seed's figures and the paired difference over seeds
(`style_space.seed_paired`); the picture is the first pair's.
"""
import io
import os

from absl import app, flags, logging

from stylepred_jax.cli._common import FLAGS, define_config, run_main
from stylepred_jax import io_util, style_space
from stylepred_jax.evaluation.labelled import window_set as labelled_window_set
from stylepred_jax.experiment import setup
from stylepred_jax.predictor import load

_CONFIG = define_config()
_OTHER = flags.DEFINE_string("other", None, "A second workdir (e.g. the FC + Gaussian ablation).")
_W = flags.DEFINE_integer("windows_per_label", 64, "Test windows per style.")
_PAIR = flags.DEFINE_multi_string("pair", [], "A_DIR:B_DIR, one training seed of each model "
                                  "(repeat per seed); replaces --other.")


def _measure(dirs: list[str], ws, tsne: bool):
  """Per workdir: (model name, its summary, per-window values, t-SNE embedding or None)."""
  out = []
  for d in dirs:
    p = load(d)
    name = f"{p.config.model.name} ({p.config.model.encoder} + {p.config.model.latent})"
    f = style_space.style_features(p, ws.windows[:, :ws.past])
    summ, per = style_space.separation(f, ws.labels, ws.clusters)
    if out and name == out[0][0]:
      name = f"{name} [{d}]"                   # two workdirs of the same kind of model
    out.append((name, {"workdir": d, **summ}, per, style_space.tsne(f) if tsne else None))
  return out


def _pairs() -> list[tuple[str, str]]:
  if _PAIR.value and _OTHER.value:
    raise app.UsageError("--pair replaces --other: give one or the other")
  pairs = [tuple(x.split(":")) for x in _PAIR.value]
  bad = [x for x, p in zip(_PAIR.value, pairs) if len(p) != 2 or not all(p)]
  if bad:
    raise app.UsageError(f"--pair={bad[0]!r}: expected A_DIR:B_DIR")
  return pairs


def _write_picture(emb: dict, out: dict, ws) -> None:
  """style_space.csv (the embedding) and, with matplotlib, style_space.png."""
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


def _body():
  c = _CONFIG.value
  e = c.eval
  pairs = _pairs()
  ws = labelled_window_set(setup(c).dataset, "test", _W.value, int(e.past), int(e.horizon),
                           int(e.seed), bool(e.wrap_euler))
  first = list(pairs[0]) if pairs else [FLAGS.workdir] + ([_OTHER.value] if _OTHER.value else [])
  measured = [_measure(first, ws, True)] + [_measure(list(p), ws, False) for p in pairs[1:]]
  out = {name: summ for name, summ, _, _ in measured[0]}
  emb = {name: x for name, _, _, x in measured[0]}
  res = {"windows_per_label": _W.value, "labels": list(ws.label_names), "models": out}
  per_seed = [style_space.paired(m[0][2], m[1][2], ws.clusters) for m in measured if len(m) == 2]
  if per_seed:
    (a, *_), (b, *_) = measured[0]
    res["paired"] = {f"{a} - {b}": per_seed[0]}
  if pairs:
    res["seeds"] = [{"models": {name: summ for name, summ, _, _ in m}, "paired": d}
                    for m, d in zip(measured, per_seed)]
    res["paired_over_seeds"] = {f"{a} - {b}": style_space.seed_paired(
        [m[0][2] for m in measured], [m[1][2] for m in measured], ws.clusters)}
  os.makedirs(FLAGS.workdir, exist_ok=True)
  io_util.atomic_write_json(os.path.join(FLAGS.workdir, "style_space.json"), res)
  _write_picture(emb, out, ws)
  print(res)


def main() -> None:
  run_main(_body)


if __name__ == "__main__":
  main()
