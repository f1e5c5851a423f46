"""The project's errors. Each names what is wrong (file and line, config key, step)."""


class StylePredError(Exception):
  """Base of every error the project raises on purpose; mains print it in one line."""


class ConfigError(StylePredError, ValueError):
  """A config value is invalid, or differs from the workdir's record."""


class DataFileError(StylePredError, ValueError):
  """A data file is missing, malformed or out of bounds; the message names the file."""


class NonFiniteError(StylePredError, FloatingPointError):
  """Training produced a non-finite loss or gradient."""
