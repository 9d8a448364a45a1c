"""What a QA rule reports: one :class:`Finding` per problem, with one of three outcomes.

As in USD's validation framework, a rule's result on an asset is kept apart in three kinds:

- ``failed``: the asset breaks the rule (severity ``error``);
- ``could-not-check``: the rule could not be evaluated (input missing or unreadable); the
  message says why. It carries the rule's severity, so an unverifiable error rule still
  blocks a render at ``--fail-on error``;
- ``warning``: the asset passes but something deserves a look (severity ``warning``).

The type is the one :class:`assetkit.findings.Finding` that ingest's checks return too; a QA
finding has ``catalog``, ``rule`` and ``outcome`` set.
"""

from __future__ import annotations

from ..findings import OUTCOMES, Finding, Outcome

__all__ = ["LIBRARY", "OUTCOMES", "SEVERITIES", "CannotCheck", "Finding", "Outcome", "at_or_above", "summarise"]

SEVERITIES = ("error", "warning")  # of a QA finding (and the --fail-on levels)
LIBRARY = "library"  # the catalog of findings about the library as a whole (the root layer)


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
