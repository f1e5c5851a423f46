"""The benchmarks' pure parts: `bench_train.py`'s interval of a median over paired rounds,
`pool_bench.py`'s reading and pooling of runs, and `profile_train.py`'s trace arithmetic."""
import importlib.util
import pathlib

import numpy as np
import pytest
from scipy import stats


def _load(name: str):
  """benchmarks/<name>.py as a module (the folder is not a package)."""
  path = pathlib.Path(__file__).resolve().parents[1] / "benchmarks" / f"{name}.py"
  spec = importlib.util.spec_from_file_location(name, path)
  module = importlib.util.module_from_spec(spec)
  spec.loader.exec_module(module)
  return module


bench = _load("bench_train")
prof = _load("profile_train")
pool = _load("pool_bench")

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


# A run's first lines as bench_train.py prints them (the Zen 1 of docs/performance.md's
# twenty-fourth round; the per-round list shortened).
LOG = """device: cpu x1, 2 cpus, AMD EPYC (family 23 model 1; avx avx2 f16c fma)  jax 0.10.2  kernels=fast
model: paper size, lstm_hidden=1024, 11.00 M params, frame 81-D (25 joints), N=5
train  : batch 32, K=10: 1.50 steps/s (664.9 ms/step); floor 544 / 535 / 494 ms: 1.20x / 1.22x / \
1.29x the floor (medians of 15 paired rounds; 95 % bootstrap interval of the N-frame median \
1.17-1.27x; per round vs the 1-frame floor: 1.22 1.25); compiled temp 122 MiB; 0 page faults/step
rollout: batch 256 x 25 steps: 3532 ms, 1812 sequence-steps/s; floor 2978 / 2923 / 2939 ms: \
1.16x / 1.19x / 1.24x the floor (medians of 15 paired rounds; 95 % bootstrap interval of the \
N-frame median 1.15-1.23x; per round vs the 1-frame floor: 1.17 1.18); compiled temp 123 MiB
"""


def test_t975_is_scipys_student_t_quantile():
  for df in range(1, 31):
    assert pool.t975(df) == pytest.approx(stats.t.ppf(0.975, df), abs=6e-4)
  assert pool.t975(200) == 1.96
  with pytest.raises(ValueError, match="df >= 1"):
    pool.t975(0)


def test_pool_reads_the_medians_and_intervals_of_a_bench_log():
  run = pool.parse_log(LOG, "train", "a.log")
  assert run.machine == "cpu x1, 2 cpus, AMD EPYC (family 23 model 1; avx avx2 f16c fma)"
  assert (run.ms, run.factor, run.rounds, run.interval) == (664.9, 1.20, 15, (1.17, 1.27))
  roll = pool.parse_log(LOG, "rollout", "a.log")
  assert (roll.ms, roll.factor, roll.interval) == (3532.0, 1.16, (1.15, 1.23))
  with pytest.raises(ValueError, match="b.log: no 'device"):
    pool.parse_log(LOG.split("\n", 1)[1], "train", "b.log")
  with pytest.raises(ValueError, match="c.log: no 'train' line"):
    pool.parse_log(LOG.split("train  :")[0], "train", "c.log")


def test_pool_reads_a_record_as_bench_train_writes_it(tmp_path):
  rec = {"machine": "m", "commit": "abc1234", "train": bench._record(0.6, [0.5, 0.49, 0.45],
                                                [[r, r * 1.02, r * 1.1] for r in ROUNDS])}
  path = tmp_path / "r.json"
  path.write_text(__import__("json").dumps(rec))
  run = pool.read_run(str(path), "train")
  assert run.factor == np.median(ROUNDS) and run.rounds == 15 and run.ms == pytest.approx(600.0)
  assert run.interval == pytest.approx(bench.median_interval(ROUNDS))
  assert run.commit == "abc1234" and "(" + str(path) + ", abc1234)" in pool.summary([run], "train", 1.3)[1]
  with pytest.raises(ValueError, match="r.json: not a bench_train.py --record file with a 'rollout'"):
    pool.read_run(str(path), "rollout")
  (tmp_path / "bad.json").write_text('{"machine": \n ]')
  with pytest.raises(ValueError, match="bad.json: line 2: not valid JSON"):
    pool.read_run(str(tmp_path / "bad.json"), "train")


def test_the_interval_over_runs_is_the_student_t_interval_of_their_mean():
  runs = [1.31, 1.28, 1.36, 1.31, 1.29]
  mean, lo, hi = pool.run_interval(runs)
  ref = stats.t.interval(0.95, len(runs) - 1, loc=np.mean(runs), scale=stats.sem(runs))
  assert mean == pytest.approx(np.mean(runs)) and (lo, hi) == pytest.approx(ref, abs=1e-3)
  with pytest.raises(ValueError, match="two or more runs"):
    pool.run_interval([1.2])
  lines = pool.summary([pool.parse_log(LOG, "train", "a.log"),
                        pool.parse_log(LOG.replace("1.20x /", "1.29x /"), "train", "b.log")],
                       "train", 1.3)
  assert "2 of 2 runs at or under 1.30x" in lines[-1] and "upper end above it" in lines[-1]


def test_occupancy_counts_running_ops_and_products_over_the_span():
  ivs = [(0, 10, True), (5, 15, False), (20, 25, True), (20, 22, True)]
  occ = prof.occupancy(ivs)
  assert occ == {(0, 0): 5, (1, 1): 5 + 3, (2, 1): 5, (1, 0): 5, (2, 2): 2}
  assert sum(occ.values()) == 25                              # first start to last end
  assert prof.occupancy([(0, 4, False)] * 3) == {(2, 0): 4}    # three at once capped at two


def test_split_steps_cuts_at_the_largest_gaps_not_inside_a_long_op():
  step = [(0, 50, True), (10, 12, False), (55, 60, False)]    # a 43-unit hole inside the long op
  three = [[(a + o, b + o, p) for a, b, p in step] for o in (0, 100, 200)]
  got = prof.split_steps([iv for s in three[::-1] for iv in s], 3)
  assert got == [sorted(s) for s in three]
  assert prof.split_steps(step, 1) == [sorted(step)]


def test_split_by_calls_groups_by_the_call_that_holds_each_start():
  """A hole inside a step larger than the gap between steps (which `split_steps` would cut
  at) stays inside its step when the calls' spans are known; a duplicated span counts once."""
  step = [(0, 10, "a"), (25, 30, "b")]                        # a 15-unit hole inside the step
  two = [[(a + o, b + o, t) for a, b, t in step] for o in (0, 32)]
  flat = [iv for s in two for iv in s]
  assert prof.split_steps(flat, 2) != two
  calls = [(-1, 31), (31, 63), (31, 63), (70, 80)]
  assert prof.split_by_calls(flat + [(100, 101, "late")], calls) == two


def test_hlo_instructions_marks_the_matmul_and_not_the_elementwise_ops():
  import jax
  import jax.numpy as jnp
  f = jax.jit(lambda a, b: jnp.tanh(a @ b) + 1.0)
  text = f.lower(jnp.ones((8, 16)), jnp.ones((16, 32))).compile().as_text()
  ins = prof.hlo_instructions(text)
  products = [n for n, (_, _, p) in ins.items() if p]
  assert products and all(ins[n][1] == "f32[8,32]" for n in products)
  assert any(op != "parameter" and not p for op, _, p in ins.values())   # the tanh/add


def test_union_length_merges_overlaps_and_keeps_gaps():
  assert prof.union_length([]) == 0.0
  assert prof.union_length([(0.0, 2.0), (1.0, 3.0), (5.0, 6.0), (5.5, 5.7)]) == pytest.approx(4.0)
  assert prof.union_length([(4.0, 5.0), (0.0, 1.0)]) == pytest.approx(2.0)


def test_phases_come_from_the_op_names_of_a_compiled_train_step():
  import jax
  import jax.numpy as jnp

  def step(w, x):
    g = jax.grad(lambda w: jnp.sum(jnp.tanh(x @ w) ** 2))(w)
    return w - 0.1 * g
  text = jax.jit(step).lower(jnp.ones((16, 32)), jnp.ones((8, 16))).compile().as_text()
  names = prof.hlo_op_names(text)
  phases = {prof.phase_of(n) for n in names.values()}
  assert {"forward", "backward", "update"} <= phases
  assert prof.phase_of("jit(f)/transpose(jvp())/dot_general") == "backward"
  assert prof.phase_of("jit(f)/jvp(Model.step)/tanh") == "forward"
  assert prof.phase_of("jit(f)/sub") == "update"


def test_jax_times_reports_each_tests_compiles_through_xdist(tmp_path):
  """`pytest --jax-times=N` (tests/jax_times.py) under xdist (one worker: the numbers travel
  to the controller in the reports): the test that jits a new function shows its compile,
  the one that does not shows none, and each file's totals."""
  import os
  import subprocess
  import sys
  (tmp_path / "pytest.ini").write_text("[pytest]\n")
  (tmp_path / "test_a.py").write_text(
      "import jax, jax.numpy as jnp\n"
      "def test_jits():\n    assert float(jax.jit(lambda x: jnp.sin(x) * 3)(jnp.ones(7))[0]) > 2\n")
  (tmp_path / "test_b.py").write_text("def test_plain():\n    assert 1 + 1 == 2\n")
  env = dict(os.environ, PYTHONPATH=str(pathlib.Path(__file__).resolve().parent), JAX_PLATFORMS="cpu")
  out = subprocess.run([sys.executable, "-m", "pytest", "-p", "jax_times", "--jax-times=5", "-n", "1",
                        "-p", "no:cacheprovider", "-q"], cwd=tmp_path, env=env, capture_output=True,
                       text=True, timeout=300)
  assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-2000:]
  rows = {line.split()[-1]: line.split() for line in out.stdout.splitlines()
          if line.endswith(("test_jits", "test_plain", ".py", "tests")) and line.split()[0][0].isdigit()}
  wall, trace, lower, xla, compiles, hits = rows["test_a.py::test_jits"][:6]
  assert int(compiles) >= 1 and float(xla) > 0 and float(wall) >= float(xla)
  assert rows["test_b.py::test_plain"][4] == "0"
  assert rows["test_a.py"][4] == compiles and rows["test_b.py"][4] == "0"
  assert "JAX time of the 2 slowest of 2 tests" in out.stdout and "all 2 tests" in out.stdout
