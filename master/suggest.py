"""Names a mistyped name may have meant, said the one way every message says them."""
from __future__ import annotations

import difflib
from typing import Iterable


CLEAR_TYPO = 0.85      # a name this like the one typed (difflib's ratio) is what was meant


def close_names(name: str, names: Iterable[str], n: int = 3) -> list[str]:
    """The known names most like `name`: close spellings first, then names that hold it whole (a
    user's 'mass' is the caravan's 'sprung_mass' or 'unsprung_mass', which spelling alone misses)."""
    known = list(dict.fromkeys(names))
    close = difflib.get_close_matches(name, known, n=n)
    if close and difflib.SequenceMatcher(None, name, close[0]).ratio() >= CLEAR_TYPO:
        return close[:1]                  # a slip of a letter or two: that name, no others beside it
    holding = [k for k in known if name and name.lower() in k.lower() and k not in close]
    return (close + holding)[:n]


def did_you_mean(name: str, names: Iterable[str], n: int = 3) -> str:
    """' (did you mean 'a', 'b'?)', or '' where no known name is like `name`."""
    close = close_names(name, names, n)
    return f" (did you mean {', '.join(repr(c) for c in close)}?)" if close else ""
