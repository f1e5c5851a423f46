"""`python -m experiments.analyze` = `stylepred-analyze`: see `stylepred_jax/cli/analyze.py`."""
from stylepred_jax.cli.analyze import main

if __name__ == "__main__":
  main()
