"""``python -m fpfm_cli`` is the ``fpfm`` command."""

from fpfm_cli.cli.app import app

app(prog_name="fpfm")
