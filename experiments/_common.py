"""Shared pieces of the absl mains: config flag, logging, one-line project errors."""
from __future__ import annotations

import sys

from absl import app, flags, logging
from ml_collections import config_flags

from stylepred_jax.errors import StylePredError
from stylepred_jax.log_util import setup_logging

FLAGS = flags.FLAGS


def define_config(lock: bool = True):
  cfg = config_flags.DEFINE_config_file("config", None, "ml-collections config file "
                                        "(configs/X.py[:arg]).", lock_config=lock)
  flags.DEFINE_string("workdir", None, "Directory for checkpoints and results.")
  flags.DEFINE_bool("print_config", False, "Print the resolved config (with the comments of "
                    "stylepred_jax/configs/base.py) and exit.")
  flags.mark_flags_as_required(["config"])
  return cfg


def print_config(config) -> None:
  from stylepred_jax.configs import describe
  print(describe.annotated(config))


def run_main(body) -> None:
  """app.run(body) where project errors print as one line and exit 1."""
  def main(argv):
    if len(argv) > 1:
      raise app.UsageError(f"unexpected arguments: {argv[1:]}")
    setup_logging()
    if FLAGS.print_config:
      print_config(FLAGS.config)
      return
    if not FLAGS.workdir:
      raise app.UsageError("--workdir is required")
    try:
      body()
    except StylePredError as e:
      logging.error("%s: %s", type(e).__name__, e)
      sys.exit(1)
  app.run(main)
