"""`python -m experiments.evaluate` = `stylepred-evaluate`: see `stylepred_jax/cli/evaluate.py`."""
from stylepred_jax.cli.evaluate import main

if __name__ == "__main__":
  main()
