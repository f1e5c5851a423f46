"""Fuzz the BVH and H3.6M readers with mutants of real files; print counts per outcome.

  python benchmarks/fuzz_readers.py --bvh=FILE.bvh --h36m=S1/walking_1.txt [--n=1000]

Each mutant (truncation, garbage tokens, huge numbers, UTF-16, stray bytes,
broken braces, wrong counts, superscript digits, deep nesting, ...; see
tests/mutants.py) must either parse to finite values of the right shape or
raise the project's error naming the file. Each read runs in a worker
process with a time limit, so a hang counts as "timeout".
"""
from __future__ import annotations

import argparse
import collections
import concurrent.futures as cf
import pathlib
import sys
import tempfile

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "tests"))
sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

from mutants import check_bvh, check_h36m, mutate, outcome  # noqa: E402


def _one(args):
  kind_of_file, path = args
  from stylepred_jax.data import bvh, h36m
  if kind_of_file == "bvh":
    return outcome(path, bvh.read, check_bvh)
  return outcome(path, h36m.parse_text, check_h36m)


def main():
  ap = argparse.ArgumentParser()
  ap.add_argument("--bvh", required=True)
  ap.add_argument("--h36m", required=True)
  ap.add_argument("--n", type=int, default=1000, help="mutants per reader")
  ap.add_argument("--frames", type=int, default=40, help="frames kept from each source file")
  ap.add_argument("--timeout", type=float, default=20.0)
  args = ap.parse_args()
  lines = pathlib.Path(args.bvh).read_bytes().split(b"\n")
  ft = next(i for i, l in enumerate(lines) if l.startswith(b"Frame Time"))
  body = lines[ft + 1:ft + 1 + args.frames]
  head = [b"Frames:\t%d" % len(body) if l.startswith(b"Frames:") else l for l in lines[:ft + 1]]
  sources = {"bvh": b"\n".join(head + body) + b"\n",
             "h36m": b"\n".join(pathlib.Path(args.h36m).read_bytes().split(b"\n")[:args.frames]) + b"\n"}
  counts = {k: collections.Counter() for k in sources}
  kinds = {k: collections.Counter() for k in sources}
  with tempfile.TemporaryDirectory() as d, cf.ProcessPoolExecutor(2) as pool:
    jobs = []
    for k, data in sources.items():
      rng = np.random.default_rng(0)
      for i in range(args.n):
        kind, mdata = mutate(data, rng)
        p = pathlib.Path(d) / f"{k}_{i:05d}.{'bvh' if k == 'bvh' else 'txt'}"
        p.write_bytes(mdata)
        kinds[k][kind] += 1
        jobs.append((k, kind, pool.submit(_one, (k, str(p)))))
    for k, kind, fut in jobs:
      try:
        res = fut.result(timeout=args.timeout)
      except cf.TimeoutError:
        res = "timeout"
      counts[k][res if res in ("parsed, finite", "project error with file") else f"FAIL {res}"] += 1
  bad = 0
  for k in sources:
    print(f"{k}: {sum(counts[k].values())} mutants ({', '.join(f'{n} {c}' for c, n in sorted(kinds[k].items()))})")
    for res, n in counts[k].most_common():
      print(f"  {n:5d}  {res}")
      bad += n if res.startswith("FAIL") else 0
  print("all outcomes are 'parsed, finite' or 'project error with file'" if not bad
        else f"{bad} mutants had another outcome")
  sys.exit(1 if bad else 0)


if __name__ == "__main__":
  main()
