"""Shared fixtures of the page tests: a small SYNTHETIC page (naraehon_fit.page.synthetic), written once per
worker, and its map."""

from __future__ import annotations

import pathlib
import shutil

import pytest

from naraehon_fit.page import load_page_config, map_page
from naraehon_fit.page.synthetic import make_page, write_page

ROWS, COLS = 40, 56


@pytest.fixture(scope="session")
def synthetic_page():
    """The SYNTHETIC page (1% relative noise) and its truth."""
    return make_page(ROWS, COLS, noise=0.01, seed=3)


@pytest.fixture(scope="session")
def page_dir(tmp_path_factory, synthetic_page) -> pathlib.Path:
    """The page written as TIFF frames with its page.yaml (tiles of 16 x 16)."""
    d = tmp_path_factory.mktemp("page")
    cfg = write_page(d, synthetic_page, "tiff")
    cfg.write_text(cfg.read_text().replace("chunk: {rows: 32, cols: 32}", "chunk: {rows: 16, cols: 16}"))
    return d


@pytest.fixture(scope="session")
def mapped(page_dir, tmp_path_factory):
    """(MapResult, folder) of the page mapped in this process (a copy of the page folder)."""
    d = tmp_path_factory.mktemp("mapped")
    shutil.copytree(page_dir, d, dirs_exist_ok=True)
    result = map_page(load_page_config(d / "page.yaml"))
    return result, d
