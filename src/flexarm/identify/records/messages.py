"""How the readers' one-line messages quote what they name: a column or a cell shortened to
stay readable, a list of columns cut after eight, an option as a user types it in a shell."""

from __future__ import annotations

import shlex

_SHOW = 60  # longest name or cell quoted in a message


def show(text: str) -> str:
    """``repr`` of a name or cell, shortened so that a message stays one readable line."""
    if len(text) > _SHOW:
        return repr(text[:_SHOW]) + f"... ({len(text)} characters)"
    return repr(text)


def show_names(names: list[str]) -> str:
    """The first eight names of a header, each shortened, and how many there are."""
    shown = ", ".join(n[:_SHOW] for n in names[:8])
    return shown + (f", ... ({len(names)} columns)" if len(names) > 8 else "")


def cli_option(*words: str) -> str:
    """An option as a user types it in a shell (quoted where needed)."""
    return " ".join(shlex.quote(w) for w in words)
