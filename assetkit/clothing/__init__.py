"""Clothing: displacement-map garments in the body's UV space and mesh head accessories.

- :mod:`.categories` — the category list (extensible) and what each category allows.
- :mod:`.sidecar` — strict ``asset.json`` validation.
- :mod:`.findings` — the check ids and the factory of the shared :class:`~assetkit.findings.Finding`.
- :mod:`.maps` — image-map checks (OpenImageIO); :mod:`.coverage` — UV coverage masks.
- :mod:`.meshes` — mesh checks (pymeshlab); :mod:`.payload` — mesh → USD payload layer.
- :mod:`.catalog` — ``catalogs/clothing.usda``; :mod:`.ingest` — the ingest domain.
- :mod:`.outfits` — outfit sampling rules; :mod:`.info` — ``assetkit info`` summary.
- :mod:`.domain` — the declaration; :mod:`.paths` — the on-disk layout. QA re-checks the stored
  copies in :mod:`assetkit.qa.clothing_rules`.
"""
