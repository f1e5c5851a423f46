"""Shared pieces of the absl mains: config flag, logging, one-line project errors."""
from __future__ import annotations

import re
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


def _parse_flags(argv):
  """Flag parsing whose errors (a misspelled --config.key, a bad value) print as one short
  message, the useful part ("Did you mean ...") first, instead of a chained traceback."""
  try:
    return FLAGS(argv)
  except Exception as e:  # noqa: BLE001 - absl and ml_collections raise many types here
    msgs, cur = [], e
    while cur is not None:
      msgs.append(str(cur).strip())
      cur = cur.__cause__ or cur.__context__
    hint = next((re.search(r'Did you mean "[^"]+" instead of "[^"]+"\?', m) for m in msgs
                 if "Did you mean" in m), None)
    detail = hint.group(0) if hint else (msgs[-1] or type(e).__name__).splitlines()[0]
    sys.stderr.write(f"error: {detail}\n  (while parsing flags; see --helpfull)\n")
    sys.exit(2)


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
  app.run(main, flags_parser=_parse_flags)
