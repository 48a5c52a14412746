"""``python -m lidarplace``: the same as the ``lidarplace`` command."""

from .cli import run

if __name__ == "__main__":
    run()
