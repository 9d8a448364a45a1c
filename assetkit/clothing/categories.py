"""Clothing categories and what each one allows.

Two kinds of asset: ``garment`` (displacement maps in the body's UV space, follows the posed
body) and ``accessory`` (a mesh parented to a joint). Add a category by appending a
:class:`Category` to :data:`CATEGORIES`; sidecar validation, ingest, the catalog and the
outfit sampler read only this table.
"""

from __future__ import annotations

from dataclasses import dataclass

GARMENT = "garment"
ACCESSORY = "accessory"
SIDES = ("left", "right", "both")
GENDER_FITS = ("male", "female", "unisex")


@dataclass(frozen=True)
class Category:
    """``sided``: the sidecar must say ``side`` (left/right/both hand or wrist).
    ``parent_joint``: the joint an accessory mesh is parented to (accessories only)."""

    name: str
    kind: str
    sided: bool = False
    parent_joint: str = ""


CATEGORIES: list[Category] = [
    Category("top", GARMENT),
    Category("bottom", GARMENT),  # trousers, skirts, shorts, and shoes with them
    Category("gloves", GARMENT, sided=True),
    Category("watch", GARMENT, sided=True),
    Category("bracelet", GARMENT, sided=True),
    Category("ring", GARMENT, sided=True),
    Category("headwear", ACCESSORY, parent_joint="head"),
    Category("facewear", ACCESSORY, parent_joint="head"),
    Category("glasses", ACCESSORY, parent_joint="head"),
]


def category(name: str) -> Category | None:
    """The category called ``name``, or None."""
    for c in CATEGORIES:
        if c.name == name:
            return c
    return None


def require_category(name: str) -> Category:
    """The category called ``name``, for names validation has already accepted (KeyError otherwise)."""
    found = category(name)
    if found is None:
        raise KeyError(f"unknown clothing category {name!r}")
    return found


def category_names(kind: str | None = None) -> list[str]:
    """Category names in table order, optionally only of one kind."""
    return [c.name for c in CATEGORIES if kind is None or c.kind == kind]
