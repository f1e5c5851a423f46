"""Learning curves of a workdir: metrics.jsonl -> curves.png (loss terms, P, lr, val error).

  stylepred-curves --workdir=DIR

Also writes DIR/curves.csv (step and every logged scalar), to re-plot.
"""
import json
import os

from absl import app, flags

from stylepred_jax import io_util

_WORKDIR = flags.DEFINE_string("workdir", None, "A training workdir.")
flags.mark_flags_as_required(["workdir"])


def _main(argv):
  del argv
  recs = [json.loads(l) for l in open(os.path.join(_WORKDIR.value, "metrics.jsonl"))]
  keys = sorted({k for r in recs for k in r if k != "step"})
  io_util.atomic_write_text(os.path.join(_WORKDIR.value, "curves.csv"),
                            "step," + ",".join(keys) + "\n" + "".join(
                                f"{r['step']}," + ",".join("" if r.get(k) is None else str(r[k])
                                                           for k in keys) + "\n" for r in recs))
  import matplotlib
  matplotlib.use("Agg")
  import matplotlib.pyplot as plt
  panels = [("loss terms", [k for k in keys if k.startswith("l_")] + ["loss"]),
            ("schedules: P (left), lr (right)", ["p_teacher"]), ("val error (rad)", ["val_error"])]
  fig, axes = plt.subplots(1, 3, figsize=(13, 3.5))
  for ax, (title, ks) in zip(axes, panels):
    for k in ks:
      pts = [(r["step"], r[k]) for r in recs if r.get(k) is not None]
      if pts:
        ax.plot(*zip(*pts), label=k, marker="." if k == "val_error" else None)
    if title.startswith("schedules"):
      pts = [(r["step"], r["learning_rate"]) for r in recs if r.get("learning_rate") is not None]
      if pts:
        ax.twinx().plot(*zip(*pts), color="tab:orange", label="learning_rate")
    ax.set_title(title)
    ax.set_xlabel("step")
    if title == "loss terms":
      ax.set_yscale("log")
    if ax.get_legend_handles_labels()[0]:
      ax.legend(fontsize=7)
    elif title.startswith("val"):
      ax.text(0.5, 0.5, "validation was off in this run\n(train.val_every = 0)", ha="center",
              va="center", transform=ax.transAxes, fontsize=9, color="gray")
  fig.tight_layout()
  io_util.atomic_savefig(fig, os.path.join(_WORKDIR.value, "curves.png"), dpi=110)
  print(f"wrote {_WORKDIR.value}/curves.png and curves.csv")


def main() -> None:
  app.run(_main)


if __name__ == "__main__":
  main()
