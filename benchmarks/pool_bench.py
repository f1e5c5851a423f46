"""Several runs of `bench_train.py` on one machine, pooled (docs/performance.md, twenty-fifth round).

  python benchmarks/pool_bench.py RUN [RUN ...] [--work train|rollout] [--target 1.3]

Each RUN is a `bench_train.py --record` JSON file or a saved text log of its output (the
`device:` line and the `train  :` / `rollout:` lines; a log gives each run's medians, a record
its rounds too). Runs are grouped by the machine their `device:` line names
(`host.machine()`; a record also names its commit, which the run's line shows: pool runs
of the same step code), and for each machine the tool prints every run's factor against the
N-frame floor with its own interval, then the runs together:

  * the mean of the runs' medians with a Student-t 95 % interval over runs. The runs are the
    independent units here: one run's bootstrap interval over its 15 paired rounds leaves out
    the machine's drift between runs, which on this project's machines moved a run's median
    by more than that interval's width (twenty-fourth round: 1.20x (1.17-1.27x), then 1.29x);
  * how many runs read at or under `--target`, and whether the interval's upper end does.

The t interval assumes the run medians scatter normally around the machine's own value; with
two or three runs it is wide, which is the honest width. Nothing here is needed by the
library or the tests; the parsing and the interval are pure and tested (tests/test_bench.py).
"""
from __future__ import annotations

import argparse
import json
import math
import re
import statistics
import sys
from typing import NamedTuple

# Student-t 0.975 quantiles for 1..30 degrees of freedom (scipy.stats.t.ppf; tests compare).
_T975 = (12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179,
         2.160, 2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064,
         2.060, 2.056, 2.052, 2.048, 2.045, 2.042)

_DEVICE = re.compile(r"^device: (.*?)  jax ")
_FACTORS = (r" floor [\d /]+ ms: ([\d.]+)x / [\d.]+x / [\d.]+x the floor \(medians of (\d+) paired "
            r"rounds; 95 % bootstrap interval of the N-frame median ([\d.]+)-([\d.]+)x")
_WORK = {"train": re.compile(r"^train\s*:.*?\(([\d.]+) ms/step\);" + _FACTORS),
         "rollout": re.compile(r"^rollout:.*?: ([\d.]+) ms, .*?;" + _FACTORS)}


class Run(NamedTuple):
  source: str
  machine: str
  ms: float
  factor: float             # the run's median factor against the N-frame floor
  rounds: int
  interval: tuple[float, float]
  commit: str | None = None  # the checkout a record was made from (a text log does not say)


def t975(df: int) -> float:
  """The 0.975 quantile of Student's t with `df` >= 1 degrees of freedom (1.96 beyond 30)."""
  if df < 1:
    raise ValueError(f"t975: needs df >= 1, got {df}")
  return _T975[df - 1] if df <= len(_T975) else 1.96


def parse_log(text: str, work: str, source: str = "<log>") -> Run:
  """The `work` line ("train" or "rollout") of a `bench_train.py` text log, as a Run."""
  machine = next((m.group(1) for m in map(_DEVICE.match, text.splitlines()) if m), None)
  if machine is None:
    raise ValueError(f"{source}: no 'device: ...  jax' line; expected bench_train.py's output")
  for line in text.splitlines():
    m = _WORK[work].match(line)
    if m:
      ms, factor, rounds, lo, hi = m.groups()
      return Run(source, machine, float(ms), float(factor), int(rounds), (float(lo), float(hi)))
  raise ValueError(f"{source}: no {work!r} line with an N-frame interval; expected "
                   f"bench_train.py's output (a run with that line)")


def parse_record(rec: dict, work: str, source: str = "<record>") -> Run:
  """The `work` entry of a `bench_train.py --record` JSON object, as a Run."""
  try:
    w = rec[work]
    factors = [float(r[0]) for r in w["factors"]]
    return Run(source, str(rec["machine"]), float(w["ms"]), statistics.median(factors),
               len(factors), (float(w["interval"][0]), float(w["interval"][1])), rec.get("commit"))
  except (KeyError, IndexError, TypeError, ValueError) as e:
    raise ValueError(f"{source}: not a bench_train.py --record file with a {work!r} entry "
                     f"({type(e).__name__}: {e})") from None


def read_run(path: str, work: str) -> Run:
  with open(path, encoding="utf-8") as f:
    text = f.read()
  if text.lstrip().startswith("{"):
    try:
      rec = json.loads(text)
    except json.JSONDecodeError as e:
      raise ValueError(f"{path}: line {e.lineno}: not valid JSON ({e.msg})") from None
    return parse_record(rec, work, path)
  return parse_log(text, work, path)


def run_interval(factors: list[float]) -> tuple[float, float, float]:
  """(mean, lower, upper): the mean of the runs' factors and its Student-t 95 % interval,
  the runs as independent units (needs two or more)."""
  n = len(factors)
  if n < 2:
    raise ValueError(f"run_interval: needs two or more runs, got {n}")
  mean, sd = statistics.fmean(factors), statistics.stdev(factors)
  half = t975(n - 1) * sd / math.sqrt(n)
  return mean, mean - half, mean + half


def summary(runs: list[Run], work: str, target: float) -> list[str]:
  """The printed lines for runs of one machine."""
  out = [f"machine: {runs[0].machine}"]
  for k, r in enumerate(runs, 1):
    out.append(f"  run {k} ({r.source}{', ' + r.commit if r.commit else ''}): {work} {r.ms:.1f} ms, "
               f"{r.factor:.2f}x the N-frame floor (its {r.rounds} rounds: "
               f"{r.interval[0]:.2f}-{r.interval[1]:.2f}x)")
  under = sum(r.factor <= target for r in runs)
  if len(runs) < 2:
    out.append(f"  one run: {under} of 1 at or under {target:.2f}x; no interval over runs")
    return out
  mean, lo, hi = run_interval([r.factor for r in runs])
  out.append(f"  over {len(runs)} runs: mean {mean:.3f}x, 95 % t interval {lo:.3f}-{hi:.3f}x "
             f"(runs as the independent units, {len(runs) - 1} df); {under} of {len(runs)} runs at "
             f"or under {target:.2f}x; the interval's upper end "
             f"{'at or under' if hi <= target else 'above'} it")
  return out


def main(argv: list[str] | None = None) -> int:
  ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  ap.add_argument("runs", nargs="+", help="bench_train.py --record JSON files or text logs")
  ap.add_argument("--work", default="train", choices=sorted(_WORK))
  ap.add_argument("--target", type=float, default=1.3)
  args = ap.parse_args(argv)
  try:
    runs = [read_run(p, args.work) for p in args.runs]
  except (OSError, ValueError) as e:
    print(f"pool_bench: {e}", file=sys.stderr)
    return 2
  by_machine: dict[str, list[Run]] = {}
  for r in runs:
    by_machine.setdefault(r.machine, []).append(r)
  for group in by_machine.values():
    print("\n".join(summary(group, args.work, args.target)))
  return 0


if __name__ == "__main__":
  sys.exit(main())
