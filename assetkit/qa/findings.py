"""What a QA rule reports: one :class:`Finding` per problem, with one of three outcomes.

As in USD's validation framework, a rule's result on an asset is kept apart in three kinds:

- ``failed``: the asset breaks the rule (severity ``error``);
- ``could-not-check``: the rule could not be evaluated (input missing or unreadable); the
  message says why. It carries the rule's severity, so an unverifiable error rule still
  blocks a render at ``--fail-on error``;
- ``warning``: the asset passes but something deserves a look (severity ``warning``).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from enum import Enum

SEVERITIES = ("error", "warning")
LIBRARY = "library"  # the catalog of findings about the library as a whole (the root layer)


class Outcome(str, Enum):
    FAILED = "failed"
    COULD_NOT_CHECK = "could-not-check"
    WARNING = "warning"


OUTCOMES = tuple(o.value for o in Outcome)


@dataclass(frozen=True, order=True)
class Finding:
    """One QA result. Field order is the sort order of reports (stable, diffable).

    ``catalog``: the catalog it concerns (``library`` for the root layer); ``rule``: the rule
    id; ``asset``: asset id (sequence id, texture id, garment id, layer name) or ``""``;
    ``file``: path relative to the library root or ``""``; ``check``: the finer check name
    inside the rule (a USD validator's rule, a texture/clothing check id) or ``""``.
    """

    catalog: str
    rule: str
    asset: str
    file: str
    check: str
    outcome: str
    severity: str
    message: str

    def __post_init__(self):
        if self.outcome not in OUTCOMES:
            raise ValueError(f"outcome must be one of {OUTCOMES}, got {self.outcome!r}")
        if self.severity not in SEVERITIES:
            raise ValueError(f"severity must be one of {SEVERITIES}, got {self.severity!r}")
        if not self.catalog:
            raise ValueError("a finding names its catalog (a domain, or 'library')")

    def to_dict(self) -> dict:
        return asdict(self)


def at_or_above(finding: Finding, level: str) -> bool:
    """True if ``finding`` counts at ``--fail-on level`` (``error``: error severity only;
    ``warning``: every finding)."""
    if level not in SEVERITIES:
        raise ValueError(level)
    return level == "warning" or finding.severity == "error"


def summarise(findings: list[Finding], catalogs: tuple[str, ...]) -> dict[str, dict[str, int]]:
    """``{catalog: {outcome: count}}`` over ``catalogs`` (zeros included), in that order."""
    out = {c: {o: 0 for o in OUTCOMES} for c in catalogs}
    for f in findings:
        out[f.catalog][f.outcome] += 1
    return out


class CannotCheck(Exception):
    """Raised inside a rule (or by the context it reads) when the rule cannot be evaluated."""

    def __init__(self, reason: str, asset: str = "", file: str = ""):
        super().__init__(reason)
        self.reason, self.asset, self.file = reason, asset, file
