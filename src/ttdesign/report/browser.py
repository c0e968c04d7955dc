"""Headless Chromium: the report's PDF (print-to-PDF), screenshots and laid-out pages.

Chromium is optional (Debian's ``chromium``; ``.ci/run`` installs it): :func:`find_chromium`
returns None without it and the callers say so in one line. Every run is offline (host names
resolve nowhere, a proxy that refuses) with a fresh profile folder, so runs side by side do
not meet and a page that needed the network would show it.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
from collections.abc import Sequence
from pathlib import Path

__all__ = [
    "CHROMIUM_NAMES",
    "OFFLINE_FLAGS",
    "BrowserError",
    "dump_dom",
    "find_chromium",
    "print_to_pdf",
    "run_chromium",
    "screenshot",
]

#: Executable names tried in turn (``TTDESIGN_CHROMIUM`` names one explicitly).
CHROMIUM_NAMES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")
#: No network: every host name fails to resolve and every proxied request is refused.
OFFLINE_FLAGS = (
    "--host-resolver-rules=MAP * ~NOTFOUND",
    "--proxy-server=127.0.0.1:9",
    "--proxy-bypass-list=<-loopback>",
    "--disable-background-networking",
    "--disable-component-update",
    "--no-first-run",
)


class BrowserError(RuntimeError):
    """Chromium ran but did not produce what was asked; the message says why in one line."""


def find_chromium() -> str | None:
    """The Chromium executable: ``$TTDESIGN_CHROMIUM`` if set, else the first of
    :data:`CHROMIUM_NAMES` on the PATH; None if there is none.

    Returns
    -------
    str | None
        Its path, or None.
    """
    explicit = os.environ.get("TTDESIGN_CHROMIUM")
    if explicit:
        return shutil.which(explicit)
    return next((found for name in CHROMIUM_NAMES if (found := shutil.which(name))), None)


def run_chromium(args: Sequence[str], timeout: float = 120.0, executable: str | None = None) -> str:
    """Run headless Chromium offline with ``args``; its standard output.

    Parameters
    ----------
    args : Sequence[str]
        Chromium's arguments.
    timeout : float
        Wait for Chromium (s).
    executable : str | None
        Chromium; None to find it.

    Returns
    -------
    str
        Its standard output.
    """
    exe = executable or find_chromium()
    if exe is None:
        raise BrowserError("no Chromium found (install Debian's chromium, or set TTDESIGN_CHROMIUM)")
    with tempfile.TemporaryDirectory(prefix="ttdesign-chromium-") as profile:
        command = [
            exe,
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--hide-scrollbars",
            f"--user-data-dir={profile}",
            *OFFLINE_FLAGS,
            *args,
        ]
        try:
            done = subprocess.run(command, capture_output=True, text=True, timeout=timeout, check=False)
        except subprocess.TimeoutExpired:
            raise BrowserError(f"Chromium did not finish within {timeout:g} s") from None
    if done.returncode != 0:
        last = (done.stderr.strip().splitlines() or ["no message"])[-1]
        raise BrowserError(f"Chromium exited with status {done.returncode}: {last}")
    return done.stdout


def print_to_pdf(page: Path, timeout: float = 180.0) -> bytes:
    """The PDF bytes of the HTML file ``page`` printed by Chromium (its print stylesheet, no
    header or footer).

    Parameters
    ----------
    page : Path
        The HTML file.
    timeout : float
        Wait for Chromium (s).

    Returns
    -------
    bytes
        The PDF.
    """
    with tempfile.TemporaryDirectory(prefix="ttdesign-pdf-") as tmp:
        out = Path(tmp) / "page.pdf"
        flags = [f"--print-to-pdf={out}", "--no-pdf-header-footer", "--run-all-compositor-stages-before-draw"]
        run_chromium([*flags, page.as_uri()], timeout)
        data = out.read_bytes() if out.is_file() else b""
    if not data.startswith(b"%PDF"):
        raise BrowserError("Chromium wrote no PDF")
    return data


def screenshot(url: str, out: Path, width: int, height: int, wait_ms: int = 3000, timeout: float = 120.0) -> Path:
    """A PNG of ``url`` at ``width`` x ``height`` CSS pixels after ``wait_ms`` of virtual time.

    Parameters
    ----------
    url : str
        The page.
    out : Path
        The PNG file.
    width : int
        Window width (CSS pixels).
    height : int
        Window height (CSS pixels).
    wait_ms : int
        Virtual time for its scripts (ms).
    timeout : float
        Wait for Chromium (s).

    Returns
    -------
    Path
        The PNG file.
    """
    run_chromium(
        [f"--window-size={width},{height}", f"--virtual-time-budget={wait_ms}", f"--screenshot={out}", url], timeout
    )
    if not out.is_file():
        raise BrowserError("Chromium wrote no screenshot")
    return out


def dump_dom(url: str, width: int, height: int, wait_ms: int = 2000, timeout: float = 120.0) -> str:
    """The document of ``url`` after its scripts ran, laid out at ``width`` x ``height``.

    Parameters
    ----------
    url : str
        The page.
    width : int
        Window width (CSS pixels).
    height : int
        Window height (CSS pixels).
    wait_ms : int
        Virtual time for its scripts (ms).
    timeout : float
        Wait for Chromium (s).

    Returns
    -------
    str
        The serialized DOM.
    """
    return run_chromium(
        [f"--window-size={width},{height}", f"--virtual-time-budget={wait_ms}", "--dump-dom", url], timeout
    )
