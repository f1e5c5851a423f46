"""`benchmarks/bench_train.py`'s interval of a median over paired rounds."""
import importlib.util
import pathlib

import numpy as np
import pytest
from scipy import stats

_PATH = pathlib.Path(__file__).resolve().parents[1] / "benchmarks" / "bench_train.py"
_spec = importlib.util.spec_from_file_location("bench_train", _PATH)
bench = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(bench)

# The 15 per-round factors (against the 1-frame floor) of one quiet run (docs/performance.md,
# fourteenth round).
ROUNDS = [1.00, 1.34, 1.35, 1.33, 1.16, 1.29, 1.23, 1.39, 1.39, 1.19, 1.54, 1.26, 1.24, 1.40, 1.27]


def test_median_interval_is_scipys_percentile_bootstrap_and_brackets_the_median():
  lo, hi = bench.median_interval(ROUNDS)
  assert (lo, hi) == bench.median_interval(ROUNDS)                  # seeded: reproducible
  assert min(ROUNDS) <= lo <= np.median(ROUNDS) <= hi <= max(ROUNDS)
  ref = stats.bootstrap((np.asarray(ROUNDS),), np.median, n_resamples=20000, method="percentile",
                        random_state=np.random.default_rng(1)).confidence_interval
  assert lo == pytest.approx(ref.low, abs=0.02) and hi == pytest.approx(ref.high, abs=0.02)


def test_median_interval_narrows_with_more_rounds_of_the_same_spread():
  wide = bench.median_interval(ROUNDS[:5])
  narrow = bench.median_interval(ROUNDS * 3)
  assert narrow[1] - narrow[0] < wide[1] - wide[0]
  assert bench.median_interval([1.25] * 7) == (1.25, 1.25)
