"""absl logging set-up for the experiment mains: INFO for us, orbax's chatter dropped."""
import logging as std_logging

from absl import logging


class _DropLibraryInfo(std_logging.Filter):
  def filter(self, record: std_logging.LogRecord) -> bool:
    noisy = "orbax" in record.pathname or "etils" in record.pathname
    if "xla_bridge" in record.pathname and "Unable to initialize backend" in record.getMessage():
      return False                          # "no libtpu" on every CPU/GPU run: not news
    if logging.get_verbosity() > logging.INFO:   # --verbosity=1 (debug) or more: everything
      return True
    return not (noisy and record.levelno < std_logging.WARNING)


_FILTER = _DropLibraryInfo()


def setup_logging() -> None:
  """INFO for this project; orbax / etils below WARNING and the libtpu notice dropped, both in
  the absl mains and in library use (where absl's records reach Python's root logger)."""
  if logging.get_verbosity() < logging.INFO:      # keep a higher --verbosity the user asked for
    logging.set_verbosity(logging.INFO)
  logging.get_absl_handler().addFilter(_FILTER)
  absl_logger = std_logging.getLogger("absl")
  if _FILTER not in absl_logger.filters:
    absl_logger.addFilter(_FILTER)
