"""`python -m suturecli` runs the CLI."""

from .cli import run

run()
