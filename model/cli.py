"""Command-line entry: bad input ends with one 'error: ...' line and exit status 2."""
import sys

from pvred_blender.core.errors import PVREDError


def main_entry(main):
    try:
        sys.exit(main())
    except PVREDError as err:
        print(f"error: {err}", file=sys.stderr)
        sys.exit(2)
