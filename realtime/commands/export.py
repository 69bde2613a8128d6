"""Placeholder for the `export` command; replaced by its issue's work."""

from realtime.errors import RealtimeError


def add_arguments(parser) -> None:
    parser.add_argument("rest", nargs="*")


def run(args) -> int:
    raise RealtimeError("the export command is not built yet")
