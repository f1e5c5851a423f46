"""Evaluate the latest checkpoint in --workdir (or a parameter-free baseline).

  python -m experiments.evaluate --config=configs/synthetic.py --workdir=DIR
"""
from absl import app, flags
from ml_collections import config_flags

from stylepred_jax.log_util import setup_logging

from stylepred_jax.trainer import evaluate, report_markdown, setup

_CONFIG = config_flags.DEFINE_config_file("config", None, "ml-collections config file.",
                                          lock_config=True)
_WORKDIR = flags.DEFINE_string("workdir", None, "Directory with checkpoints; results go to DIR/eval.")
flags.mark_flags_as_required(["config", "workdir"])


def main(argv):
  if len(argv) > 1:
    raise app.UsageError(f"unexpected arguments: {argv[1:]}")
  setup_logging()
  res = evaluate(setup(_CONFIG.value), _WORKDIR.value)
  print(report_markdown(res))


if __name__ == "__main__":
  app.run(main)
