"""Headless Chromium for the viewer's tests and benchmark: Debian's ``chromium`` and ``chromium-driver``, driven
by selenium, with WebGL2 rendered by SwiftShader (the CPU) and one CSS pixel per screen pixel."""

from __future__ import annotations

import shutil
from typing import Any

__all__ = ["chromium_paths", "headless_chromium"]


def chromium_paths() -> tuple[str | None, str | None]:
    """(chromium, chromedriver) on PATH, None where missing."""
    return shutil.which("chromium") or shutil.which("chromium-browser"), shutil.which("chromedriver")


def headless_chromium(window: tuple[int, int]) -> Any:
    """A selenium Chrome driver of Debian's headless Chromium with a ``window`` (width, height) in pixels.

    **Raises:** ``RuntimeError`` if chromium or chromedriver is not installed.
    """
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    chromium, driver = chromium_paths()
    if chromium is None or driver is None:
        raise RuntimeError("Debian's chromium and chromium-driver are not installed")
    opts = webdriver.ChromeOptions()
    for a in (
        "--headless=new",
        "--no-sandbox",
        "--disable-dev-shm-usage",
        "--use-angle=swiftshader",
        "--enable-unsafe-swiftshader",
        "--force-device-scale-factor=1",
        f"--window-size={window[0]},{window[1]}",
    ):
        opts.add_argument(a)
    opts.binary_location = chromium
    return webdriver.Chrome(service=Service(driver), options=opts)
