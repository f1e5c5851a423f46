"""`python -m experiments.compare` = `stylepred-compare`: see `stylepred_jax/cli/compare.py`."""
from stylepred_jax.cli.compare import main

if __name__ == "__main__":
  main()
