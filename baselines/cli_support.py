"""What every command line of the project shares (``auv-eval``, ``auv-train``, ``auv-sweep``): reading
``--env-kwargs key=value`` items and reporting a failure as one line and an exit status.

A support module, not a command: the CLIs import it, and it imports no CLI (``agents`` builds on ``baselines``,
never on another package's command-line module).
"""

from __future__ import annotations

import ast
import sys
from typing import Any

__all__ = ["parse_env_kwargs", "run_reporting_errors"]


def parse_env_kwargs(items: list[str] | None) -> dict[str, Any]:
    """``["goal_radius=3", "action_mode=heading"]`` -> ``{"goal_radius": 3, "action_mode": "heading"}``.

    Values are read as Python literals (numbers, True/False/None, quoted strings, lists, dicts) with
    :func:`ast.literal_eval` -- never ``eval`` -- and fall back to plain strings. A key given twice is a
    ``ValueError`` (which one was meant is unknown).
    """
    from auv_current_env.io import short_repr

    out: dict[str, Any] = {}
    for item in items or []:
        if "=" not in item:
            raise ValueError(f"--env-kwargs entries must look like key=value, got {short_repr(item)}")
        key, raw = item.split("=", 1)
        key = key.strip()
        if not key.isidentifier():
            raise ValueError(f"--env-kwargs key must be an option name, got {short_repr(key)}")
        if key in out:
            raise ValueError(f"--env-kwargs gives {key} twice ({short_repr(out[key])} and {short_repr(raw)}); "
                             "give each option once")
        try:
            value = ast.literal_eval(raw)
        except (ValueError, SyntaxError, TypeError, MemoryError, RecursionError):
            value = raw
        out[key] = value
    return out



def run_reporting_errors(prog: str, func, *args) -> int:
    """``func(*args)``, with every failure of the input or the machine reported as one line on stderr and an
    exit status: 2 for bad input (``ValueError``: every reader raises only that), 1 for a file or system error
    (``OSError``, ``MemoryError``, ``RecursionError``), 130 on Ctrl-C, and 141 (as a shell reports SIGPIPE),
    silently, when the reader of the output has gone (``auv-eval ... | head``). Other exceptions are bugs and keep
    their traceback."""
    import os

    from auv_current_env.io import one_line

    try:
        return func(*args)
    except BrokenPipeError:
        # what is still buffered for the closed pipe must not fail again at exit (the Python docs' recipe)
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except ValueError as exc:
        print(f"{prog}: error: {one_line(exc)}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"{prog}: error: {one_line(exc)}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130
    except (MemoryError, RecursionError) as exc:
        print(f"{prog}: error: out of {'memory' if isinstance(exc, MemoryError) else 'stack'} "
              f"({type(exc).__name__}{': ' + one_line(exc, 300) if str(exc) else ''})", file=sys.stderr)
        return 1
