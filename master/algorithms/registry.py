"""The co-simulation algorithms by name: adding one is a module with its Strategy and a line here."""
from __future__ import annotations

from .adaptive import Adaptive
from .base import Strategy
from .ecco import Ecco
from .fixed import Fixed
from .gauss_seidel import GaussSeidel

STRATEGIES: dict[str, type[Strategy]] = {}
_ALIASES: dict[str, str] = {}


def register(cls: type[Strategy]) -> type[Strategy]:
    """Make an algorithm selectable by its name and aliases."""
    for alias in (cls.name, *cls.aliases):
        owner = _ALIASES.get(alias)
        if owner is not None and owner != cls.name:
            raise ValueError(f"algorithm name {alias!r} is taken by {owner!r}")
    STRATEGIES[cls.name] = cls
    _ALIASES.update({alias: cls.name for alias in (cls.name, *cls.aliases)})
    return cls


def unregister(name: str) -> None:
    cls = STRATEGIES.pop(name)
    for alias in (cls.name, *cls.aliases):
        _ALIASES.pop(alias, None)


for _cls in (Fixed, GaussSeidel, Adaptive, Ecco):     # the registry: one line per algorithm
    register(_cls)
ALGORITHMS = tuple(STRATEGIES)


def canonical_name(name) -> str | None:
    """The algorithm's registered name for a name or alias (any case), or None."""
    return _ALIASES.get(str(name).strip().lower())


def strategy_class(name: str) -> type[Strategy]:
    """The Strategy of an algorithm name or alias; ValueError naming the choices."""
    canonical = canonical_name(name)
    if canonical is None:
        raise ValueError(f"AlgorithmSettings.name: unknown algorithm {name!r} "
                         f"(choose from {', '.join(STRATEGIES)})")
    return STRATEGIES[canonical]
