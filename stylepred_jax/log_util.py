"""absl logging set-up for the experiment mains: INFO for us, orbax's chatter dropped."""
import logging as std_logging

from absl import logging


class _DropLibraryInfo(std_logging.Filter):
  def filter(self, record: std_logging.LogRecord) -> bool:
    noisy = "orbax" in record.pathname or "etils" in record.pathname
    if "xla_bridge" in record.pathname and "Unable to initialize backend" in record.getMessage():
      return False                          # "no libtpu" on every CPU/GPU run: not news
    return not (noisy and record.levelno < std_logging.WARNING)


def setup_logging() -> None:
  logging.set_verbosity(logging.INFO)
  logging.get_absl_handler().addFilter(_DropLibraryInfo())
