"""Small helpers shared by the text-format readers (H3.6M, BVH)."""


def is_number(token: str) -> bool:
  """True when `float(token)` parses (used to name the offending token in errors)."""
  try:
    float(token)
    return True
  except ValueError:
    return False
