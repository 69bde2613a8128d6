"""Placeholder for the `render` command; replaced by its issue's work."""

from realtime.errors import RealtimeError


def add_arguments(parser) -> None:
    parser.add_argument("rest", nargs="*")


def run(args) -> int:
    raise RealtimeError("the render command is not built yet")
