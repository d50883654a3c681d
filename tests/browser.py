"""Open a local page in headless Chromium (Debian's chromium, driven by
playwright) and report what loaded: every image decoded, every video's
metadata read, every request answered; a screenshot is saved."""

import shutil

import pytest

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")

VIDEOS = """Promise.all(Array.from(document.querySelectorAll('video')).map(v => new Promise(done => {
    const report = () => done({src: v.getAttribute('src'), duration: v.duration, width: v.videoWidth});
    if (v.readyState >= 1) return report();
    v.addEventListener('loadedmetadata', report);
    v.addEventListener('error', () => done({src: v.getAttribute('src'), duration: -1, width: 0}));
    v.load();
})))"""


def open_page(path, screenshot):
    """Load ``path`` (an HTML file); returns (images, videos, failed requests)
    with images as {src: decoded?} and videos as a list of dicts."""
    if CHROMIUM is None:
        pytest.skip("Chromium is not installed (.ci/run installs Debian's chromium)")
    sync_api = pytest.importorskip("playwright.sync_api")
    failed = []
    with sync_api.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox", "--disable-gpu"])
        try:
            page = browser.new_page(viewport={"width": 1300, "height": 1000})
            page.on("requestfailed", lambda r: failed.append(f"{r.url} ({r.failure})"))
            page.on("response", lambda r: failed.append(f"{r.url} ({r.status})") if r.status >= 400 else None)
            page.goto(path.resolve().as_uri(), wait_until="load")
            images = dict(
                page.evaluate(
                    "Array.from(document.images).map(i => [i.getAttribute('src'), i.complete && i.naturalWidth > 0])"
                )
            )
            videos = page.evaluate(VIDEOS)
            page.screenshot(path=str(screenshot))
        finally:
            browser.close()
    return images, videos, failed
