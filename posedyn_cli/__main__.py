"""Allow ``python -m posedyn_cli``."""

from posedyn_cli.cli import main

if __name__ == "__main__":
    main()
