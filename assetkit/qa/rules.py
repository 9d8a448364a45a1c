"""Which QA rules run, in which order, and the selection by id or group.

Run order: the library-wide integrity and USD rules, then each domain's rules in registry
order (:mod:`assetkit.domains`, each declaration's ``qa_rule_modules``), then coverage. The
rule base class is :mod:`assetkit.qa.rule`; ``assetkit qa --list-rules`` documents exactly what
runs.
"""

from __future__ import annotations

import importlib
from collections.abc import Iterable, Iterator
from types import ModuleType

from .. import domains
from ..errors import BadArgument
from . import coverage, integrity, usd_rules
from .findings import LIBRARY, CannotCheck
from .rule import Rule, register, rules_of

__all__ = ["CannotCheck", "Rule", "all_rules", "iter_rule_info", "register", "rules_markdown", "select_rules"]


def rule_modules() -> list[ModuleType]:
    """The modules defining rules, in run order."""
    out: list[ModuleType] = [integrity, usd_rules]
    for domain in domains.DOMAINS:
        out.extend(importlib.import_module(name) for name in domain.qa_rule_modules)
    out.append(coverage)
    return out


def catalogs() -> tuple[str, ...]:
    """What a finding can concern: ``library`` (the root layer) and every domain, registry order."""
    return (LIBRARY, *domains.names())


def all_rules() -> list[type[Rule]]:
    """Every registered rule, in run order (integrity first, coverage last)."""
    out = [cls for module in rule_modules() for cls in rules_of(module)]
    known = catalogs()
    for cls in out:
        if cls.catalog not in known:
            raise TypeError(f"{cls.__name__}: catalog {cls.catalog!r} is not 'library' or a registered domain")
    return out


def _expand(items: Iterable[str], known: list[str]) -> set[str]:
    out: set[str] = set()
    for item in items:
        item = item.strip()
        if not item:
            continue
        # "poses" or "poses.*" selects a group; an exact id selects one rule.
        group = item.removesuffix(".*")
        hits = [r for r in known if r == item or r.startswith(group + ".")]
        if not hits:
            raise BadArgument(f"unknown QA rule {item!r}; see `assetkit qa --list-rules` (known: {', '.join(known)})")
        out.update(hits)
    return out


def select_rules(rules: Iterable[str] | None = None, skip: Iterable[str] | None = None) -> list[Rule]:
    """Instances of the rules to run: all, or those named in ``rules`` (ids or group prefixes
    like ``poses``), minus those in ``skip``. Unknown names raise :class:`BadArgument`."""
    classes = all_rules()
    known = [c.id for c in classes]
    chosen = _expand(rules, known) if rules else set(known)
    chosen -= _expand(skip or (), known)
    return [c() for c in classes if c.id in chosen]


def iter_rule_info() -> Iterator[dict]:
    for cls in all_rules():
        yield cls.info()


def rules_markdown() -> str:
    """The rules as a Markdown table (the README's QA table is this output)."""
    lines = ["| rule | severity | catalog | checks that |", "| --- | --- | --- | --- |"]
    lines += [f"| `{r['id']}` | {r['severity']} | {r['catalog']} | {r['description']} |" for r in iter_rule_info()]
    return "\n".join(lines) + "\n"
