"""The JSON report: findings as records, sorted, keys sorted, no timestamps, so two reports
of the same library are byte-identical and reports of two states diff finding by finding."""

from __future__ import annotations

import json
from pathlib import Path

from ..atomic import atomic_write_text
from ..schema import QA_REPORT_SCHEMA_VERSION
from .run import QAReport


def report_to_dict(report: QAReport) -> dict:
    return {
        "schema_version": QA_REPORT_SCHEMA_VERSION,
        "library": report.library,
        "library_content_hash": report.content_hash,
        "rules": sorted(report.rules, key=lambda r: r["id"]),
        "summary": report.summary,
        "findings": [f.to_dict() for f in report.findings],
        "coverage": report.coverage,
    }


def report_to_json(report: QAReport) -> str:
    return json.dumps(report_to_dict(report), indent=1, sort_keys=True, ensure_ascii=False) + "\n"


def write_json_report(report: QAReport, path: str | Path) -> Path:
    path = Path(path)
    atomic_write_text(path, report_to_json(report))
    return path
