"""The paper's Table 1 analogue: NPSS between random halves of motion sets.

  stylepred-analyze --h36m_root=/path/to/h3.6m/dataset \
      --stylized_root=/path/to/bandai2-walk/data --workdir=DIR [--action=walking]

Draws 100 seeded sequences of 60 frames from H3.6M (one action, then all
actions) and from stylized walking, splits each set in two random halves and
computes NPSS between them, sequence by sequence, 10 times. Writes
DIR/npss_table.{json,md} beside the paper's values.
"""
import os

from absl import app, flags, logging

from stylepred_jax import analysis, io_util
from stylepred_jax.configs import h36m as h36m_config, stylized_walk
from stylepred_jax.data import h36m as h36m_data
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


def _data(h36m_root: str, stylized_root: str, action: str) -> analysis.Table1Data:
  """The two datasets as their configs build them (H3.6M training subjects; all walking clips)."""
  hc = h36m_config.get_config()
  hc.data.root = h36m_root
  ds = setup(hc).dataset
  sc = stylized_walk.get_config()
  sc.data.root = stylized_root
  sds = setup(sc).dataset
  raw50 = [h36m_data.with_root_velocity(h36m_data.load_file(f))
           for s in hc.data.train_subjects for sub in (1, 2)
           if (f := h36m_data.file_path(h36m_root, s, action, sub)).is_file()]
  return analysis.Table1Data(ds.clips["train"], ds.labels["train"], ds.label_names.index(action),
                             ds.layout, sds.clips["train"] + sds.clips["val"] + sds.clips["test"],
                             sds.layout, raw50)


def _main(argv):
  del argv
  setup_logging()
  out = analysis.table1(_data(_H36M.value, _STYL.value, _ACTION.value), _ACTION.value, _NUM.value,
                        _LEN.value, _REPEATS.value, _SEED.value)
  md = analysis.table1_markdown(out)
  io_util.atomic_write_json(os.path.join(_WORKDIR.value, "npss_table.json"), out)
  io_util.atomic_write_text(os.path.join(_WORKDIR.value, "npss_table.md"), md)
  print(md)
  logging.info("wrote %s/npss_table.{json,md}", _WORKDIR.value)


def main() -> None:
  app.run(_main)


if __name__ == "__main__":
  main()
