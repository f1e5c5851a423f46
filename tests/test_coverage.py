"""Measured coverage of the printed 95 % intervals (docs/protocols.md "Intervals").

Simulated tables: unit means N(0.5, 0.1^2), 4 to 64 windows per unit (unequal),
window noise; with seeds, a per-seed shift N(0, 0.05^2) and a seed x unit
interaction N(0, 0.03^2). The interval must cover the true mean >= 93 % of the
time at every unit count from 2 up, and a paired cell with no true difference
may exclude 0 at most 7 % of the time.
"""
import numpy as np
import pytest

from stylepred_jax import metrics

UNITS = (2, 3, 4, 5, 8, 22)
TRIALS = 400
H = 2


def _table(rng, units, seeds, seed_sd=0.05, unit_effect=None):
  counts = rng.integers(4, 65, size=units)
  clusters = np.repeat(np.arange(units), counts)
  b = rng.normal(0.0, 0.1, size=units) if unit_effect is None else unit_effect
  errs = []
  for _ in range(seeds):
    a = rng.normal(0.0, seed_sd) if seeds > 1 else 0.0
    eps = rng.normal(0.0, 0.03, size=units) if seeds > 1 else 0.0
    base = 0.5 + a + b + eps
    errs.append(base[clusters][:, None] + rng.normal(0.0, 0.05, size=(len(clusters), H)))
  return np.stack(errs), clusters, b


def _coverage(units, seeds, rng):
  hit = 0
  for _ in range(TRIALS):
    e, cl, _ = _table(rng, units, seeds)
    s = metrics.seed_summary(e, tuple(range(H)), cl) if seeds > 1 else \
        metrics.summarize(e[0], tuple(range(H)), cl)
    lo, hi = s["ci95"][0]
    hit += lo <= 0.5 <= hi
  return hit / TRIALS


def test_summarize_keeps_its_level_at_every_unit_count():
  rng = np.random.default_rng(0)
  cov = {c: _coverage(c, 1, rng) for c in UNITS}
  print("coverage, one seed:", cov)
  assert min(cov.values()) >= 0.93, cov


@pytest.mark.parametrize("seeds", [3, 5])
def test_seed_aware_interval_keeps_its_level(seeds):
  rng = np.random.default_rng(seeds)
  cov = {c: _coverage(c, seeds, rng) for c in UNITS}
  print(f"coverage, {seeds} seeds:", cov)
  assert min(cov.values()) >= 0.93, cov


@pytest.mark.parametrize("seeds", [1, 3])
def test_paired_null_is_flagged_at_most_7_percent(seeds):
  rng = np.random.default_rng(10 + seeds)
  rates = {}
  for c in UNITS:
    flagged = 0
    for _ in range(TRIALS):
      ea, cl, b = _table(rng, c, seeds)
      counts = np.bincount(cl)
      eb = []
      for _ in range(seeds):          # B: the same units (paired), its own seeds and noise
        a = rng.normal(0.0, 0.05) if seeds > 1 else 0.0
        eps = rng.normal(0.0, 0.03, size=c) if seeds > 1 else 0.0
        eb.append((0.5 + a + b + eps)[cl][:, None] + rng.normal(0.0, 0.05, size=(len(cl), H)))
      eb = np.stack(eb)
      s = (metrics.seed_paired_summary(ea, eb, (0, 1), cl) if seeds > 1
           else metrics.paired_summary(ea[0], eb[0], (0, 1), cl))
      flagged += s["excludes_zero"][0]
      assert len(counts) == c
    rates[c] = flagged / TRIALS
  print(f"false 'excludes 0' rate, {seeds} seed(s):", rates)
  assert max(rates.values()) <= 0.07, rates


def test_interval_matches_the_textbook_t_interval_with_equal_units():
  rng = np.random.default_rng(3)
  u = rng.normal(size=5)
  e = np.repeat(u, 4)[:, None]
  s = metrics.summarize(e, (0,), np.repeat(np.arange(5), 4))
  from scipy import stats
  half = stats.t.ppf(0.975, 4) * u.std(ddof=1) / np.sqrt(5)
  np.testing.assert_allclose(s["ci95"][0], [u.mean() - half, u.mean() + half], rtol=1e-10)


def test_holm_matches_the_step_down_rule():
  adj = metrics.holm([0.01, 0.04, 0.03, 0.2])
  np.testing.assert_allclose(adj, [0.04, 0.09, 0.09, 0.2])   # 4p1, max(3p3, 2p2), p4
