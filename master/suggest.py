"""Names a mistyped name may have meant, said the one way every message says them."""
from __future__ import annotations

import difflib
from typing import Iterable


CLEAR_TYPO = 0.85      # a name this like the one typed (difflib's ratio) is what was meant ...
CLEAR_LEAD = 0.05      # ... where the next one is clearly less like it
MIN_PART = 3           # a shorter part of a name is in too many names to point at any


def close_names(name: str, names: Iterable[str], n: int = 3) -> list[str]:
    """The known names most like `name`: close spellings first, then names that hold it whole (a
    user's 'mass' is the caravan's 'sprung_mass' or 'unsprung_mass', which spelling alone misses)."""
    known = list(dict.fromkeys(names))
    scored = sorted(((difflib.SequenceMatcher(None, name, k).ratio(), i, k) for i, k in enumerate(known)),
                    key=lambda t: (-t[0], t[1]))               # equally like it: in the order they are known
    close = [k for r, _, k in scored if r >= 0.6][:n]            # (difflib's own cutoff)
    ratios = [r for r, _, _ in scored[:len(close)]]
    if ratios and ratios[0] >= CLEAR_TYPO and (len(ratios) == 1 or ratios[0] - ratios[1] >= CLEAR_LEAD):
        return close[:1]                  # a slip of a letter or two: that name, no others beside it
    holding = ([k for k in known if name.lower() in k.lower() and k not in close]
               if len(name) >= MIN_PART else [])
    return (close + holding)[:n]


def did_you_mean(name: str, names: Iterable[str], n: int = 3) -> str:
    """' (did you mean 'a', 'b'?)', or '' where no known name is like `name`."""
    close = close_names(name, names, n)
    return f" (did you mean {', '.join(repr(c) for c in close)}?)" if close else ""
