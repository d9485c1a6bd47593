"""``python -m isasim ...``: the same as the ``isasim`` command."""
from .cli import main

if __name__ == "__main__":
    raise SystemExit(main())
