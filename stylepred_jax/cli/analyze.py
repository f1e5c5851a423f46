"""The paper's Table 1 analogue: NPSS between random halves of motion sets.

  stylepred-analyze --h36m_root=/path/to/h3.6m/dataset \
      --stylized_root=/path/to/bandai2-walk/data --workdir=DIR [--action=walking]

Draws 100 seeded sequences of 60 frames from H3.6M (one action, then all
actions) and from stylized walking, splits each set in two random halves and
computes NPSS between them, sequence by sequence, 10 times. Writes
DIR/npss_table.{json,md} beside the paper's values.
"""
import os

import numpy as np

from absl import app, flags, logging

from stylepred_jax import analysis, io_util
from stylepred_jax.configs import h36m as h36m_config, stylized_walk
from stylepred_jax.experiment import setup
from stylepred_jax.log_util import setup_logging

_H36M = flags.DEFINE_string("h36m_root", None, "Human3.6M exp-map dataset directory.")
_STYL = flags.DEFINE_string("stylized_root", None, "Stylized BVH directory (Bandai-Namco 2 walk).")
_WORKDIR = flags.DEFINE_string("workdir", None, "Output directory.")
_ACTION = flags.DEFINE_string("action", "walking", "The single H3.6M action.")
_NUM = flags.DEFINE_integer("num", 100, "Sequences per set.")
_LEN = flags.DEFINE_integer("length", 60, "Frames per sequence (25 Hz).")
_REPEATS = flags.DEFINE_integer("repeats", 10, "Random splits per set.")
_SEED = flags.DEFINE_integer("seed", 0, "Seed of the draws and the splits.")
flags.mark_flags_as_required(["h36m_root", "stylized_root", "workdir"])


def _main(argv):
  del argv
  setup_logging()
  sets = {}
  hc = h36m_config.get_config()
  hc.data.root = _H36M.value
  hexp = setup(hc)
  ds = hexp.dataset
  a = ds.label_names.index(_ACTION.value)
  sets["h36m_single_action"] = analysis.euler(analysis.draw_sequences(
      ds.clips["train"], _NUM.value, _LEN.value, _SEED.value, ds.labels["train"], a), ds.layout)
  sets["h36m_all_actions"] = analysis.euler(analysis.draw_sequences(
      ds.clips["train"], _NUM.value, _LEN.value, _SEED.value), ds.layout)
  sc = stylized_walk.get_config()
  sc.data.root = _STYL.value
  sds = setup(sc).dataset
  clips = sds.clips["train"] + sds.clips["val"] + sds.clips["test"]
  sets["stylized_walking"] = analysis.euler(analysis.draw_sequences(
      clips, _NUM.value, _LEN.value, _SEED.value), sds.layout)
  # Bandai's rest pose puts the legs near +-180 degrees, where Euler angles wrap: the jumps
  # add spectral power no motion has. Also report NPSS on angles unwrapped over time.
  sets["stylized_walking_unwrapped"] = np.unwrap(sets["stylized_walking"], axis=1)
  rows = {}
  for name, e in sets.items():
    mean, std, vals = analysis.npss_between_halves(e, _REPEATS.value, _SEED.value)
    paper = analysis.PAPER_TABLE1.get(name.removesuffix("_unwrapped"))
    rows[name] = {"mean": mean, "std": std, "values": vals, "paper": list(paper)}
  def holds(walk):
    m = {k: rows[k]["mean"] for k in ("h36m_single_action", "h36m_all_actions")}
    return m["h36m_single_action"] < rows[walk]["mean"] < m["h36m_all_actions"]
  out = {"num": _NUM.value, "length": _LEN.value, "repeats": _REPEATS.value, "seed": _SEED.value,
         "action": _ACTION.value, "pairing": "sequence by sequence", "rows": rows,
         "ordering_holds": holds("stylized_walking"),
         "ordering_holds_unwrapped": holds("stylized_walking_unwrapped"),
         "note": "H3.6M sequences from the training subjects; stylized walking from all clips"}
  md = ["| set | NPSS (here) | paper |", "|---|---|---|"]
  for k, r in rows.items():
    md.append(f"| {k} | {r['mean']:.4f} ± {r['std']:.4f} | {r['paper'][0]:.4f} ± {r['paper'][1]:.4f} |")
  md.append(f"\nOrdering single action < stylized walking < all actions holds: {out['ordering_holds']} "
            f"(with unwrapped Euler angles: {out['ordering_holds_unwrapped']})\n")
  # Sensitivity: equally plausible readings of the paper, and the draw itself (seeds 0-4).
  from stylepred_jax.data import h36m as h36m_data
  raw50 = []
  for s_ in hc.data.train_subjects:
    for sub in (1, 2):
      f = h36m_data.file_path(hc.data.root, s_, _ACTION.value, sub)
      if f.is_file():
        raw50.append(h36m_data.with_root_velocity(h36m_data.load_file(f)))
  one = [c for c, l in zip(ds.clips["train"], ds.labels["train"]) if l == a]
  sens = {
      "h36m_single_action": analysis.sensitivity(
          lambda k: analysis.draw_sequences(one, _NUM.value, _LEN.value, k), ds.layout,
          draw_50hz=lambda k: analysis.draw_sequences(raw50, _NUM.value, 2 * _LEN.value, k)),
      "h36m_all_actions": analysis.sensitivity(
          lambda k: analysis.draw_sequences(ds.clips["train"], _NUM.value, _LEN.value, k), ds.layout),
      "stylized_walking": analysis.sensitivity(
          lambda k: analysis.draw_sequences(clips, _NUM.value, _LEN.value, k), sds.layout)}
  out["sensitivity"] = sens
  md.append("Sensitivity (mean over 5 draws of 100 sequences, [min, max] over the draws):\n")
  md.append("| reading | " + " | ".join(sens) + " |")
  md.append("|---" * (len(sens) + 1) + "|")
  for reading in sens["h36m_single_action"]:
    cells = [f"{sens[k][reading]['mean']:.2f} [{sens[k][reading]['min']:.2f}, {sens[k][reading]['max']:.2f}]"
             if reading in sens[k] else "n/a" for k in sens]
    md.append(f"| {reading} | " + " | ".join(cells) + " |")
  io_util.atomic_write_json(os.path.join(_WORKDIR.value, "npss_table.json"), out)
  io_util.atomic_write_text(os.path.join(_WORKDIR.value, "npss_table.md"), "\n".join(md))
  print("\n".join(md))
  logging.info("wrote %s/npss_table.{json,md}", _WORKDIR.value)


def main() -> None:
  app.run(_main)


if __name__ == "__main__":
  main()
