"""draccus parsing for every command line of the package (the ``lerobot-dextac-*`` tools and the modules run
with ``python -m``): on the bottom floor, so that a module of any floor may have a command line."""

from __future__ import annotations

import sys


def parse_cli[T](config_cls: type[T], argv: list[str] | None, prog: str) -> T:
    """``config_cls`` from ``argv`` (default: ``sys.argv[1:]``). A value the config's own checks refuse exits
    with the check's message, which names the bad value and what is allowed (draccus alone would only say
    that the class could not be built)."""
    import draccus
    from draccus.utils import DecodingError, ParsingError

    args = list(sys.argv[1:] if argv is None else argv)
    try:
        return draccus.parse(config_cls, args=args, prog=prog)
    except DecodingError as err:
        raise SystemExit(f"{prog}: {err}") from None
    except ParsingError as err:
        cause = err.__cause__ or err.__context__
        while cause is not None and not isinstance(cause, (ValueError, TypeError)):
            cause = cause.__cause__ or cause.__context__
        raise SystemExit(f"{prog}: {cause if cause is not None else err}") from None
