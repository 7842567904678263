"""Headless Chromium for the report: open a page from the file system, wait for its 3D
viewers, screenshot them and collect the console log (selenium + Debian's chromium and
chromium-driver; imported only when used, so eri3d never needs a browser to run)."""

from __future__ import annotations

import io
import re
import shutil
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from ..errors import InputError

CHROMIUM, CHROMEDRIVER = "/usr/bin/chromium", "/usr/bin/chromedriver"
FLAGS = (
    "--headless=new",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--enable-unsafe-swiftshader",  # WebGL on SwiftShader, without the fallback deprecation warning
    "--window-size=1200,1000",
    "--force-device-scale-factor=1",
)
ALLOWED_WARNINGS = (re.compile(r"GPU stall due to ReadPixels"),)  # a performance note of software WebGL


def available() -> str | None:
    """None when the browser test can run, else the reason it cannot."""
    try:
        import selenium  # noqa: F401
    except ImportError:
        return "selenium is not installed (pip install -e '.[test]')"
    if not (Path(CHROMIUM).exists() and Path(CHROMEDRIVER).exists()):
        return "needs Debian's chromium and chromium-driver (apt-get install chromium chromium-driver)"
    return None


@contextmanager
def chromium():
    """A headless Chromium WebDriver with a fresh profile, logging the browser console."""
    reason = available()
    if reason:
        raise InputError(f"browser: {reason}")
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    profile = Path(tempfile.mkdtemp(prefix="eri3d-chromium-"))
    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for flag in (*FLAGS, f"--user-data-dir={profile}"):
        opts.add_argument(flag)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=opts)
    try:
        yield driver
    finally:
        driver.quit()
        shutil.rmtree(profile, ignore_errors=True)


WAIT_SECONDS = 360.0
"""How long :func:`wait_for` polls by default. Chromium's software WebGL slows about ten
times when the cores are busy (the animate preview's page: ready in 8 s on 2 idle cores,
in 81 s beside two busy ones), as when the tests run in two processes."""


def wait_for(driver, js: str, timeout: float = WAIT_SECONDS) -> None:
    """Poll ``js`` (a JavaScript ``return`` statement) until it is truthy."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if driver.execute_script(js):
            return
        time.sleep(0.1)
    raise TimeoutError(f"timed out waiting for {js!r}; console: {driver.get_log('browser')}")


def show_variant(driver, viewer: str, variant: str) -> np.ndarray:
    """Select ``variant`` in the viewer ``viewer`` (CSS selector), wait until it is drawn,
    and return a screenshot of its canvas, (H, W, 3) int RGB."""
    from PIL import Image
    from selenium.webdriver.common.by import By

    driver.find_element(By.CSS_SELECTOR, f'{viewer} input.eri3d-variant[value="{variant}"]').click()
    wait_for(
        driver,
        f"const e = document.querySelector('{viewer}');"
        f"return e.dataset.state === 'ready' && e.dataset.variant === {variant!r}",
    )
    png = driver.find_element(By.CSS_SELECTOR, f"{viewer} canvas").screenshot_as_png
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)


def console_problems(driver) -> list[dict]:
    """Console entries that are errors, or warnings other than :data:`ALLOWED_WARNINGS`."""
    return [
        e
        for e in driver.get_log("browser")
        if e["level"] == "SEVERE"
        or (e["level"] == "WARNING" and not any(p.search(e["message"]) for p in ALLOWED_WARNINGS))
    ]


def external_requests(driver) -> list[str]:
    """URLs the page fetched that are not data:, blob: or file: (should be none)."""
    urls = driver.execute_script("return performance.getEntriesByType('resource').map(e => e.name)")
    return [u for u in urls if not u.startswith(("data:", "blob:", "file:"))]
