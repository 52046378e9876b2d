"""Whole pages: per-pixel pigment, grain size and optical-parameter maps from spectral image captures under
several lights, relit and viewed in a browser (issue 17).

* :mod:`.config`: the page config (``page.yaml``); :mod:`.cubes`: image-cube readers (ENVI, TIFF, per-band
  images, OpenEXR); :mod:`.captures`: calibration against white and dark references;
* :mod:`.pigments`: the library of candidate pigments; :mod:`.tables`: what a pixel needs from each, computed
  once per page; :mod:`.pixels`: the per-pixel fit; :mod:`.tiles`: one tile of a page;
* :mod:`.store`: the resumable zarr store; :mod:`.mapping`: the run (here or on Dask); :mod:`.exports`: EXR,
  PNG and page.json;
* :mod:`.render`: relighting; :mod:`.viewer`: the self-contained HTML viewer; :mod:`.synthetic`: a SYNTHETIC
  test page with its truth.
"""

from naraehon_fit.page.config import PageConfig as PageConfig, load_page_config as load_page_config
from naraehon_fit.page.mapping import MapResult as MapResult, map_page as map_page, prepare as prepare
from naraehon_fit.page.store import PageStore as PageStore

__all__ = ["MapResult", "PageConfig", "PageStore", "load_page_config", "map_page", "prepare"]
