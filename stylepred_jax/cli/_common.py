"""Shared pieces of the absl mains: config flag, logging, one-line project errors."""
from __future__ import annotations

import re
import sys

from absl import app, flags, logging
from ml_collections import config_flags

from stylepred_jax.errors import Interrupted, StylePredError
from stylepred_jax.log_util import setup_logging

FLAGS = flags.FLAGS


def _packaged() -> tuple[str, ...]:
  """The launchable configs shipped in `stylepred_jax/configs/` (every module but the shared ones)."""
  import pkgutil
  from stylepred_jax import configs
  return tuple(sorted(m.name for m in pkgutil.iter_modules(configs.__path__)
                      if m.name not in ("base", "describe")))


PACKAGED = _packaged()


def define_config(lock: bool = True):
  cfg = config_flags.DEFINE_config_file(
      "config", None, "A config: a packaged name (" + ", ".join(PACKAGED) + ") or a path to an "
      "ml-collections file, with an optional ':arg' (e.g. synthetic:smoke, h36m:cpu). Override "
      "any key with --config.<key>=<value>; --print_config lists every key with its comment.",
      lock_config=lock)
  flags.DEFINE_string("workdir", None, "Directory for checkpoints and results (created if needed).")
  flags.DEFINE_bool("print_config", False, "Print the resolved config (with the comments of "
                    "stylepred_jax/configs/base.py) and exit.")
  return cfg


def resolve_config_arg(argv: list[str]) -> list[str]:
  """`--config=NAME[:arg]` with a packaged config's bare NAME -> that file's path."""
  import importlib.util
  out = []
  for a in argv:
    if a.startswith("--config="):
      name, _, arg = a[len("--config="):].partition(":")
      if name in PACKAGED:
        path = importlib.util.find_spec(f"stylepred_jax.configs.{name}").origin
        a = f"--config={path}" + (f":{arg}" if arg else "")
    out.append(a)
  return out


def print_config(config) -> None:
  from stylepred_jax.configs import describe
  print(describe.annotated(config))


def _parse_flags(argv):
  """Flag parsing whose errors (a misspelled --config.key, a bad value) print as one short
  message, the useful part ("Did you mean ...") first, instead of a chained traceback."""
  argv = resolve_config_arg(list(argv))
  if any(a in ("--help", "-h", "--helpshort", "-?") for a in argv[1:]):
    _print_help(argv[0])
    sys.exit(0)
  try:
    return FLAGS(argv)
  except Exception as e:  # noqa: BLE001 - absl and ml_collections raise many types here
    msgs, cur = [], e
    while cur is not None:
      msgs.append(str(cur).strip())
      cur = cur.__cause__ or cur.__context__
    hint = next((re.search(r'Did you mean "[^"]+" instead of "[^"]+"\?', m) for m in msgs
                 if "Did you mean" in m), None)
    detail = hint.group(0) if hint else (msgs[-1] or type(e).__name__).splitlines()[0]
    sys.stderr.write(f"error: {detail}\n  (while parsing flags; see --helpfull)\n")
    sys.exit(2)


def _print_help(prog: str) -> None:
  import os
  main = sys.modules["__main__"]
  doc = (main.__doc__ or "").strip()
  if not doc or "see `stylepred_jax/cli" in doc:
    import importlib
    name = os.path.basename(prog).removeprefix("stylepred-").replace("-", "_").removesuffix(".py")
    try:
      doc = (importlib.import_module(f"stylepred_jax.cli.{name}").__doc__ or "").strip()
    except ImportError:
      pass
  print(doc + "\n" if doc else "", end="")
  print("\nflags:")
  seen = set()
  for module, module_flags in FLAGS.flags_by_module_dict().items():
    if not ("stylepred_jax" in module or "experiments" in module or module == "__main__"):
      continue
    for f in module_flags:
      if f.name in seen:
        continue
      seen.add(f.name)
      default = "" if f.default in (None, "", []) else f" (default: {f.default!r})"
      print(f"  --{f.name}: {f.help}{default}")
  print("\nEvery config key: --print_config. All absl flags: --helpfull.")


def run_main(body) -> None:
  """app.run(body) where project errors print as one line and exit 1."""
  def main(argv):
    if len(argv) > 1:
      raise app.UsageError(f"unexpected arguments: {argv[1:]}")
    setup_logging()
    if FLAGS.config is None:
      raise app.UsageError("--config is required (e.g. --config=synthetic:smoke; see --help)")
    from stylepred_jax.plugins import load_imports
    try:
      load_imports(FLAGS.config)
    except StylePredError as e:
      logging.error("%s: %s", type(e).__name__, e)
      sys.exit(1)
    if FLAGS.print_config:
      print_config(FLAGS.config)
      return
    if not FLAGS.workdir:
      raise app.UsageError("--workdir is required")
    try:
      body()
    except Interrupted as e:
      sys.stderr.write(f"{e}\n")
      sys.exit(e.exit_code)
    except StylePredError as e:
      logging.error("%s: %s", type(e).__name__, e)
      sys.exit(1)
  app.run(main, flags_parser=_parse_flags)
