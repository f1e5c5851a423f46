"""Rows of numbers for the readers' fast-path equality tests (`textparse.plain_table` against
the line-by-line readers): plain decimals in several formats, with tokens at the edges of
the readers' grammar put in at random, and rows one column short or long."""
from hypothesis import strategies as st

# Tokens the line-by-line readers refuse, or that sit at their edges (sanity bound, signs,
# points, exponents, whitespace inside a field, non-ASCII digits).
EDGE_TOKENS = ("", "1_0", "..", "1e", "-", "+", "+-1", "1 2", "nan", "inf", "1e999", "0x1",
               "1.5.", ".e5", "1e+-5", "abc", "\u0661", "\t1", "1\t", " 1 ", "1.", ".5", "-.5",
               "+0", "00012", "-0", "1E+2", "1e-3", "999999.9", "1000000", "-1e6", "2e6",
               "e5", "5-", "1+1", "1.e5", "-0.e-0", "1..", ".-1")


@st.composite
def numeric_rows(draw, cols: int, seps: tuple[str, ...], max_rows: int = 4) -> list[str]:
  """Up to `max_rows` rows of `cols` numbers (one row in five cols +- 1) joined by one of
  `seps`, each row's numbers in one format, in one row of three one or two of them replaced
  by `EDGE_TOKENS`."""
  rows = []
  for _ in range(draw(st.integers(0, max_rows))):
    vals = draw(st.lists(st.floats(-2e3, 2e3, allow_nan=False), min_size=cols, max_size=cols))
    fmt = draw(st.sampled_from(["{:.7f}", "{!r}", "{:e}", "{:g}", "{:+.3f}"]))
    toks = [fmt.format(v) for v in vals]
    for _ in range(draw(st.sampled_from([0, 0, 0, 0, 1, 2]))):
      toks[draw(st.integers(0, cols - 1))] = draw(st.sampled_from(EDGE_TOKENS))
    n = draw(st.sampled_from([cols] * 8 + [cols - 1, cols + 1]))
    rows.append(draw(st.sampled_from(seps)).join((toks + ["0"])[:n]))
  return rows
