"""The one findings type: what a check (at ingest) or a QA rule found about an asset.

A leaf module. A domain's checks (texture maps, garment maps, accessory meshes) return
:class:`Finding` objects with ``severity``, ``check``, ``message``, ``asset`` and ``file``; ingest
rejects on an error and records warnings; QA re-runs the same checks and passes their findings
on with its own fields filled in (``catalog``, ``rule``, ``outcome``; see
:meth:`assetkit.qa.rule.Rule.judge`), so no finding is ever translated into another type.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from enum import Enum

SEVERITIES = ("error", "warning", "info")  # info: a measurement worth recording, not a problem


class Outcome(str, Enum):  # noqa: UP042 - StrEnum would change str() of members that messages format
    """What a QA rule concluded (empty on a check's finding before a rule judges it)."""

    FAILED = "failed"
    COULD_NOT_CHECK = "could-not-check"
    WARNING = "warning"


OUTCOMES = tuple(o.value for o in Outcome)


@dataclass(frozen=True, order=True)
class Finding:
    """One result. Field order is the sort order of reports (stable, diffable).

    ``catalog``: the catalog it concerns (a domain, or ``library`` for the root layer; QA);
    ``rule``: the QA rule id (QA); ``asset``: asset id (sequence id, texture id, garment id,
    layer name) or ``""``; ``file``: the file it concerns (relative to the library root in QA,
    to the checked folder in a check's finding) or ``""``; ``check``: the finer check name
    (``maps.resolution``, a USD validator's rule, an error class name) or ``""``; ``outcome``:
    one of :data:`OUTCOMES` (QA) or ``""``; ``severity``: one of :data:`SEVERITIES`.
    """

    catalog: str = ""
    rule: str = ""
    asset: str = ""
    file: str = ""
    check: str = ""
    outcome: str = ""
    severity: str = "error"
    message: str = ""

    def __post_init__(self):
        if self.outcome and self.outcome not in OUTCOMES:
            raise ValueError(f"outcome must be one of {OUTCOMES}, got {self.outcome!r}")
        if self.severity not in SEVERITIES:
            raise ValueError(f"severity must be one of {SEVERITIES}, got {self.severity!r}")
        if self.outcome and self.severity == "info":
            raise ValueError("a QA finding is an error or a warning, not info")

    def text(self) -> str:
        """``file: message`` (or just the message), one line."""
        return f"{self.file}: {self.message}" if self.file else self.message

    def to_dict(self) -> dict:
        return asdict(self)


def check_finding(severity: str, check: str, message: str, asset: str = "", file: str = "") -> Finding:
    """A check's finding (no QA fields): ``check_finding("error", "maps.finite", "...", "top/shirt", "albedo.png")``."""
    return Finding(asset=asset, file=file, check=check, severity=severity, message=message)


def errors(findings: list[Finding]) -> list[Finding]:
    return [f for f in findings if f.severity == "error"]


def warnings(findings: list[Finding]) -> list[Finding]:
    return [f for f in findings if f.severity == "warning"]
