"""Cluster bootstrap, paired differences and NPSS against independent formulations."""
import numpy as np
import pytest

from stylepred_jax import metrics


def test_cluster_bootstrap_equals_clip_level_bootstrap_for_identical_windows():
  """Windows of one clip identical: the interval is the bootstrap over the clips' values."""
  rng = np.random.default_rng(0)
  clip_vals = rng.normal(size=(6, 3))                     # 6 clips, 3 horizons
  per_clip = 40
  windows = np.repeat(clip_vals, per_clip, axis=0)        # 240 windows
  clusters = np.repeat(np.arange(6), per_clip)
  got = metrics.cluster_bootstrap_ci(windows, clusters, seed=3)
  want = metrics.cluster_bootstrap_ci(clip_vals, np.arange(6), seed=3)
  np.testing.assert_allclose(got, want, atol=1e-12)
  naive = metrics.cluster_bootstrap_ci(windows, np.arange(240), seed=3)
  assert (naive[:, 1] - naive[:, 0] < 0.5 * (got[:, 1] - got[:, 0])).all()   # far too narrow


def test_cluster_bootstrap_matches_a_plain_loop():
  rng = np.random.default_rng(1)
  v = rng.normal(size=(30, 2))
  c = rng.integers(0, 5, 30)
  got = metrics.cluster_bootstrap_ci(v, c, num_resamples=500, seed=7)
  ids = np.unique(c)
  r = np.random.default_rng(7)
  draws = r.integers(0, len(ids), size=(500, len(ids)))
  means = np.stack([np.concatenate([v[c == ids[k]] for k in d]).mean(0) for d in draws])
  want = np.stack([np.quantile(means, 0.025, 0), np.quantile(means, 0.975, 0)], -1)
  np.testing.assert_allclose(got, want, atol=1e-12)


def test_summary_and_paired_summary():
  rng = np.random.default_rng(2)
  a = rng.normal(1.0, 0.1, size=(20, 10))
  b = a + 0.5
  c = np.repeat(np.arange(5), 4)
  s = metrics.summarize(a, (1, 3), c)
  assert s["n"] == 20 and s["n_clusters"] == 5 and len(s["ci95"]) == 2
  p = metrics.paired_summary(a, b, (1, 3), c)
  np.testing.assert_allclose(p["mean"], [-0.5, -0.5])
  assert p["excludes_zero"] == [True, True]
  one = metrics.summarize(a, (1,), np.zeros(20))
  assert one["ci95"] == [[None, None]] and one["n_clusters"] == 1


def _npss_reference(pred, gt):
  """The definition, written as loops (Gopalakrishnan et al. 2019)."""
  s_, t_, d_ = gt.shape
  emds, weights = [], []
  for s in range(s_):
    for d in range(d_):
      pp = np.real(np.fft.fft(pred[s, :, d])) ** 2
      gp = np.real(np.fft.fft(gt[s, :, d])) ** 2
      pn = pp / pp.sum() if pp.sum() > 0 else np.zeros_like(pp)
      gn = gp / gp.sum() if gp.sum() > 0 else np.zeros_like(gp)
      emds.append(np.sum(np.abs(np.cumsum(pn) - np.cumsum(gn))))
      weights.append(gp.sum())
  return float(np.average(emds, weights=weights))


def test_npss_matches_the_definition_on_random_and_real_motion():
  rng = np.random.default_rng(0)
  gt = rng.normal(size=(5, 25, 12))
  pred = gt + rng.normal(scale=0.3, size=gt.shape)
  assert metrics.npss(pred, gt) == pytest.approx(_npss_reference(pred, gt), rel=1e-10)
  t = np.linspace(0, 4 * np.pi, 25)
  walk = np.stack([np.sin(t * (1 + 0.1 * j)) + 0.2 * j for j in range(12)], -1)[None].repeat(3, 0)
  shifted = np.roll(walk, 3, axis=1)
  assert metrics.npss(shifted, walk) == pytest.approx(_npss_reference(shifted, walk), rel=1e-10)
  assert metrics.npss(walk, walk) == 0.0
  zero = walk.copy()
  zero[..., 0] = 0.0                                   # an all-zero dim: weight 0, spectrum 0
  assert np.isfinite(metrics.npss(zero, zero)) and metrics.npss(zero, zero) == 0.0
  assert metrics.npss(pred, gt) > 0


@pytest.mark.data
def test_npss_on_real_h36m(h36m_root):
  from stylepred_jax.data import h36m
  from stylepred_jax.rotations import expmap_to_euler_martinez
  x = h36m.downsample(h36m.parse_text(h36m_root / "S1" / "walking_1.txt"))
  e = np.asarray(expmap_to_euler_martinez(x[:, 3:].reshape(len(x), -1, 3)), np.float64).reshape(len(x), -1)
  gt = np.stack([e[i:i + 25] for i in range(0, 100, 25)])
  pred = np.stack([e[i + 5:i + 30] for i in range(0, 100, 25)])
  assert metrics.npss(pred, gt) == pytest.approx(_npss_reference(pred, gt), rel=1e-9)


def test_evaluation_npss_covers_the_first_second_and_unwraps_wrapping_sets():
  from stylepred_jax.evaluation.common import WindowSet, summaries
  rng = np.random.default_rng(3)
  s, t, e = 6, 40, 9
  ge = np.cumsum(rng.normal(0, 0.3, (s, t, e)), 1)
  pe = ge + rng.normal(0, 0.2, (s, t, e))
  err = np.abs(pe - ge).mean(-1)
  for wrap in (False, True):
    ws = WindowSet("w", np.zeros((s, 10 + t, 3)), np.zeros(s, np.int64), np.arange(s), ("a",),
                   10, t, 25.0, wrap_euler=wrap)
    pw, gw = (np.angle(np.exp(1j * x)) if wrap else x for x in (pe, ge))    # wrapped into (-pi, pi]
    got = summaries(err, ws, 0, (pw, gw))["average"]["npss"]
    want = metrics.npss(pe[:, :25], ge[:, :25])      # 1000 ms at 25 Hz; unwrapping restores the angles
    assert got == pytest.approx(want, rel=1e-9)
