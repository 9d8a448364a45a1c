"""Environment library: equirectangular (latlong) HDR maps as ``UsdLux.DomeLight`` catalog
entries with lighting statistics (see :mod:`.catalog`, :mod:`.latlong`, :mod:`.ingest`)."""
