"""Drive the labelling page in the system's headless Chromium (tests and benchmarks).

Uses Debian's ``chromium`` and ``chromium-driver`` packages through Selenium; nothing is
downloaded (Selenium Manager is bypassed by naming both binaries). :func:`serve_in_thread`
runs an app on a free local port for the duration of a ``with`` block.
"""

from __future__ import annotations

import shutil
import threading
from collections.abc import Iterator
from contextlib import contextmanager

CHROMIUM_FLAGS = (
    "--headless=new",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--autoplay-policy=no-user-gesture-required",
    "--window-size=1300,900",
)
CHROMIUM = ("/usr/bin/chromium", "/usr/bin/chromium-browser")
CHROMEDRIVER = ("/usr/bin/chromedriver",)


def missing_browser() -> str | None:
    """Why the browser cannot be driven here (a sentence), or None when it can."""
    try:
        import selenium  # noqa: F401
    except ImportError:
        return "selenium is not installed (pip install -e '.[test]')"
    if not any(shutil.which(p) for p in CHROMIUM):
        return "no Chromium at /usr/bin/chromium (apt-get install -y chromium chromium-driver)"
    if not any(shutil.which(p) for p in CHROMEDRIVER):
        return "no chromedriver at /usr/bin/chromedriver (apt-get install -y chromium-driver)"
    return None


def chromium_driver():
    """A Selenium driver of headless Chromium; quit it when done.

    Raises:
        RuntimeError: :func:`missing_browser` names what is missing.
    """
    reason = missing_browser()
    if reason is not None:
        raise RuntimeError(reason)
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = next(p for p in CHROMIUM if shutil.which(p))
    for flag in CHROMIUM_FLAGS:
        options.add_argument(flag)
    service = Service(next(p for p in CHROMEDRIVER if shutil.which(p)))
    return webdriver.Chrome(options=options, service=service)


@contextmanager
def serve_in_thread(app, host: str = "127.0.0.1") -> Iterator[str]:
    """Serve ``app`` (threaded) on a free port; yields its base URL."""
    import logging

    from werkzeug.serving import make_server

    logging.getLogger("werkzeug").setLevel(logging.WARNING)  # no line per request
    server = make_server(host, 0, app, threaded=True)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://{host}:{server.server_port}/"
    finally:
        server.shutdown()
        server.server_close()
        thread.join(timeout=5)


__all__ = ["CHROMIUM_FLAGS", "chromium_driver", "missing_browser", "serve_in_thread"]
