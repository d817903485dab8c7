"""Open every page of the built documentation in headless Chromium and check it.

    python docs/check_site.py [SITE] [--out DIR] [--shot PAGE ...]

``SITE`` is the built HTML (default ``docs/_build/html``). The script serves it on
127.0.0.1 (``http.server`` in a thread, a free port), opens every page in headless
Chromium through Selenium and checks that

* the page and everything it loads (styles, scripts, images, fonts) answer HTTP 200,
* every ``<img>`` resolved (``naturalWidth > 0``, lazy images loaded first),
* the browser's console has no error (level SEVERE),

then writes screenshots of a few pages (``--shot``; default: the home page, a gallery
page and an API page; ``--full``: whole pages) and ``report.json`` to ``--out`` (default ``docs/_build/site_check``).
It exits 1 if a check failed, 2 if the site or the browser is missing.

Needs Debian's ``chromium`` and ``chromium-driver`` (``/usr/bin/chromium``,
``/usr/bin/chromedriver``; ``--chromium``, ``--chromedriver`` to change) and the pip
package ``selenium`` (in the ``docs`` extra). The browser resolves no host name but
127.0.0.1: a page that needs the network fails the check, as it would offline.
"""

from __future__ import annotations

import argparse
import functools
import http.server
import json
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent
DEFAULT_SHOTS = ("index.html", "auto_gallery/plot_01_paper_figures.html", "api/toolbox.html")
CHROMIUM_FLAGS = (
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
    "--disable-dev-shm-usage", "--hide-scrollbars",
    # Only 127.0.0.1 resolves: no request leaves the machine.
    "--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE 127.0.0.1",
)

# Wait for the images (lazy ones made eager) and for MathJax, if the page has it.
_SETTLE = """
const done = arguments[arguments.length - 1];
const images = Array.from(document.images);
images.forEach(img => { img.loading = "eager"; });
const loads = images.map(img => img.complete ? Promise.resolve() :
  new Promise(res => { img.addEventListener("load", res); img.addEventListener("error", res); }));
const math = (window.MathJax && MathJax.startup && MathJax.startup.promise) || Promise.resolve();
Promise.all([...loads, math]).then(() => done(
  images.filter(img => !(img.complete && img.naturalWidth > 0)).map(img => img.getAttribute("src"))));
"""


class _Handler(http.server.SimpleHTTPRequestHandler):
    """Serves the site; remembers the status of every request."""

    statuses: dict[str, int]

    def log_request(self, code="-", size="-"):
        self.statuses[self.path.split("?")[0].split("#")[0]] = int(code) if str(code).isdigit() else 0

    def log_message(self, format, *args):  # noqa: A002 - the base class's name
        pass


def serve(site: Path) -> tuple[http.server.ThreadingHTTPServer, dict[str, int]]:
    statuses: dict[str, int] = {}
    handler = type("Handler", (_Handler,), {"statuses": statuses})
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), functools.partial(handler, directory=str(site)))
    threading.Thread(target=server.serve_forever, daemon=True).start()
    return server, statuses


def pages_of(site: Path) -> list[str]:
    """Every HTML page of the site but the theme's and Sphinx's own folders of files."""
    skip = {"_static", "_sources", "_images", "_downloads"}
    return sorted(p.relative_to(site).as_posix() for p in site.rglob("*.html")
                  if not skip & set(p.relative_to(site).parts[:-1]))


def browser(chromium: str, chromedriver: str, profile: str):
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = chromium
    for flag in CHROMIUM_FLAGS:
        options.add_argument(flag)
    options.add_argument(f"--user-data-dir={profile}")
    options.add_argument("--window-size=1280,1000")
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(executable_path=chromedriver), options=options)
    driver.set_page_load_timeout(60)
    driver.set_script_timeout(60)
    return driver


def check(site: Path, out: Path, shots, chromium: str, chromedriver: str, full: bool = False,
          only=None) -> dict:
    server, statuses = serve(site)
    base = f"http://127.0.0.1:{server.server_address[1]}/"
    pages = sorted(only) if only else pages_of(site)
    report: dict = {"site": str(site), "pages": len(pages), "images": 0, "failures": [], "screenshots": []}
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="check-site-profile-") as profile:
        driver = browser(chromium, chromedriver, profile)
        try:
            for page in pages:
                statuses.clear()
                driver.get(base + page)
                broken = driver.execute_async_script(_SETTLE)
                report["images"] += driver.execute_script("return document.images.length")
                time.sleep(0.05)  # the last requests' log lines
                status = statuses.get("/" + page)
                if status != 200:
                    report["failures"].append({"page": page, "what": "page", "status": status})
                for path, code in sorted(statuses.items()):
                    if code not in (200, 304) and path != "/" + page:
                        report["failures"].append({"page": page, "what": "request", "path": path, "status": code})
                for src in broken:
                    report["failures"].append({"page": page, "what": "image", "src": src})
                for entry in driver.get_log("browser"):
                    if entry.get("level") == "SEVERE":
                        report["failures"].append({"page": page, "what": "console", "message": entry["message"]})
                if page in shots:
                    path = out / (page.replace("/", "__").removesuffix(".html") + ".png")
                    if full:  # the whole page: a window as tall as it (at most 20000 px)
                        height = driver.execute_script("return document.documentElement.scrollHeight")
                        driver.set_window_size(1280, min(int(height) + 100, 20000))
                    driver.save_screenshot(str(path))
                    driver.set_window_size(1280, 1000)
                    report["screenshots"].append(str(path))
        finally:
            driver.quit()
            server.shutdown()
    return report


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("site", nargs="?", type=Path, default=ROOT / "_build" / "html")
    p.add_argument("--out", type=Path, default=ROOT / "_build" / "site_check")
    p.add_argument("--shot", action="append", metavar="PAGE", help="a page to screenshot (repeatable)")
    p.add_argument("--page", action="append", metavar="PAGE", help="check only this page (repeatable)")
    p.add_argument("--full", action="store_true", help="screenshots of whole pages, not of the first screen")
    p.add_argument("--chromium", default="/usr/bin/chromium")
    p.add_argument("--chromedriver", default="/usr/bin/chromedriver")
    args = p.parse_args(argv)
    site = args.site.resolve()
    if not (site / "index.html").is_file():
        print(f"check_site: no built site at {site} (build it first)", file=sys.stderr)
        return 2
    for exe in (args.chromium, args.chromedriver):
        if not Path(exe).is_file():
            print(f"check_site: {exe} not found (apt-get install chromium chromium-driver)", file=sys.stderr)
            return 2
    started = time.perf_counter()
    report = check(site, args.out, set(args.shot or DEFAULT_SHOTS), args.chromium, args.chromedriver,
                   args.full, args.page)
    report["seconds"] = round(time.perf_counter() - started, 1)
    (args.out / "report.json").write_text(json.dumps(report, indent=2) + "\n", encoding="utf-8")
    for failure in report["failures"]:
        print("FAIL", json.dumps(failure))
    print(f"check_site: {report['pages']} pages, {report['images']} images, {len(report['failures'])} failures, "
          f"{len(report['screenshots'])} screenshots in {args.out} ({report['seconds']} s)")
    return 1 if report["failures"] else 0


if __name__ == "__main__":
    raise SystemExit(main())
