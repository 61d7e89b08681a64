"""What every command-line tool of the workspace does the same way.

``emit(text)`` writes a result to stdout and survives a reader that went away
(``auv-mission --json | head -c 300``): the broken pipe ends the output quietly, stdout is
pointed at /dev/null so Python's flush at exit cannot fail again, and the tool goes on to
return its usual exit status.
"""

from __future__ import annotations

import os
import sys


def emit(text: str) -> bool:
    """Print ``text`` and flush; False (and nothing on stderr) if stdout's reader is gone."""
    try:
        print(text, flush=True)
        return True
    except BrokenPipeError:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
        return False
