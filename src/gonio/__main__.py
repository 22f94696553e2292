"""``python -m gonio``: the same command line as the ``gonio`` script."""

from gonio.cli.main import app

if __name__ == "__main__":
    app(prog_name="gonio")
