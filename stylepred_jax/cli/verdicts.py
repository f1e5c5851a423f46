"""The verdict table of docs/results.md from finished compares: one row per claim of the paper.

  stylepred-verdicts --compare=walking=/work/runs/stylized --compare=h3.6m=/work/runs/h36m

Each `--compare=SOURCE=DIR` names a compare workdir (its `compare.json`, written by
`stylepred-compare`, or by `stylepred-compare --summarize_only` for the seeds
scored so far). The claims and the rules that decide them are
`stylepred_jax.verdicts` (held / not held / undecided). Prints the markdown table.
"""
import os

from absl import app, flags

from stylepred_jax import io_util, verdicts

_COMPARE = flags.DEFINE_multi_string("compare", [], "SOURCE=DIR: a compare workdir per claim source "
                                     "(walking: the stylized-walking compare, h3.6m: the Human3.6M one).")


def _main(argv):
  if len(argv) > 1:
    raise app.UsageError(f"unexpected arguments: {argv[1:]}")
  compares, commands = {}, {}
  for item in _COMPARE.value:
    source, sep, d = item.partition("=")
    if not sep or not d:
      raise app.UsageError(f"--compare={item!r}: expected SOURCE=DIR, e.g. walking=/work/runs/stylized")
    path = os.path.join(d, "compare.json")
    if not os.path.isfile(path):
      raise app.UsageError(f"--compare={item!r}: no {path} (run stylepred-compare first)")
    compares[source] = io_util.read_json(path)
    commands[source] = f"`{source}` compare ({d})"
  print(verdicts.verdict_table(compares, commands=commands))


def main() -> None:
  app.run(_main)


if __name__ == "__main__":
  main()
