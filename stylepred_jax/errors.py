"""The project's errors. Each names what is wrong (file and line, config key, step)."""


class StylePredError(Exception):
  """Base of every error the project raises on purpose; mains print it in one line."""


class ConfigError(StylePredError, ValueError):
  """A config value is invalid, or differs from the workdir's record."""


class DataFileError(StylePredError, ValueError):
  """A data file is missing, malformed or out of bounds; the message names the file."""


class NonFiniteError(StylePredError, FloatingPointError):
  """Training produced a non-finite loss or gradient."""


class Interrupted(StylePredError):
  """Training stopped on SIGINT / SIGTERM after saving; `exit_code` is 130 or 143."""

  def __init__(self, message: str, exit_code: int):
    super().__init__(message)
    self.exit_code = exit_code
