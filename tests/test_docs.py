"""The documentation site (built by `make docs` into build/docs/html before the tests run): its
internal links resolve, the tutorials ran, and it works in headless Chromium from disk."""

import re
import shutil
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote, urlsplit

import pytest

SITE = Path(__file__).parents[1] / "build" / "docs" / "html"


@pytest.fixture(scope="module")
def site() -> Path:
    assert (SITE / "index.html").is_file(), f"{SITE} holds no site: run `make docs` first (make test does)"
    return SITE


class _Links(HTMLParser):
    """The href and src attributes of a page, and the ids it defines."""

    def __init__(self):
        super().__init__()
        self.links, self.ids = [], set()

    def handle_starttag(self, tag, attrs):
        for name, value in attrs:
            if name in ("href", "src") and value:
                self.links.append(value)
            if name == "id" and value:
                self.ids.add(value)


def _parse(page: Path) -> _Links:
    parser = _Links()
    parser.feed(page.read_text(encoding="utf-8"))
    return parser


def test_every_internal_link_and_anchor_resolves(site):
    pages = {p: _parse(p) for p in site.rglob("*.html")}
    broken = []
    for page, parsed in pages.items():
        for link in parsed.links:
            parts = urlsplit(link)
            if parts.scheme or link.startswith("//") or link.startswith("mailto:"):
                continue
            target = (page.parent / unquote(parts.path)).resolve() if parts.path else page
            if not target.exists():
                broken.append(f"{page.relative_to(site)} -> {link}")
            elif (
                parts.fragment
                and target.suffix == ".html"
                and target in pages
                and parts.fragment not in pages[target].ids
            ):
                broken.append(f"{page.relative_to(site)} -> {link} (no such anchor)")
    assert broken == []


def test_the_tutorials_ran_and_show_their_results(site):
    tutorials = sorted((site / "generated" / "tutorials").glob("[0-9][0-9]_*.html"))
    assert len(tutorials) >= 4
    paper = (site / "generated" / "tutorials" / "01_paper.html").read_text()
    # The build's own numbers: FK(0) of the NJ130 is the paper's P0 (1.37158 m, 1.62 m).
    assert re.search(r"FK\(0\)\s+\[1\.37158, -?0\.0, 1\.62, ", paper)
    assert "_images/" in paper  # its figure was drawn while the site was built
    # A command a tutorial runs reports its errors as text, which the build does not catch.
    failed = [t.name for t in tutorials if re.search(r"servoarm [a-z-]+: error:", t.read_text())]
    assert failed == []


def test_the_api_reference_and_schemas_are_generated_from_the_package(site):
    model = (site / "generated" / "api" / "model.html").read_text()
    assert 'id="servoarm.model.robot.Robot"' in model and 'id="servoarm.model.robot.Robot.ik"' in model
    schemas = (site / "generated" / "schemas.html").read_text()
    from servoarm.model.robotfile import RobotSpec

    for field in RobotSpec.model_fields:
        assert f'<code class="docutils literal notranslate"><span class="pre">{field}</span></code>' in schemas


def test_the_site_opens_from_disk_and_its_search_works_offline(site):
    from playwright.sync_api import sync_playwright

    chromium = shutil.which("chromium")
    assert chromium, "Debian's chromium is needed (make test installs it)"
    errors, requests = [], []
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium, args=["--no-sandbox"])
        page = browser.new_page()
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.on("request", lambda r: requests.append(r.url))
        page.goto((site / "index.html").as_uri())
        assert "servoarm" in page.title()
        page.goto((site / "search.html").as_uri() + "?q=symmetrical+optimum")
        page.wait_for_selector("#search-results ul.search li", timeout=30_000)
        hits = page.locator("#search-results ul.search li a").all_inner_texts()
        browser.close()
    assert errors == [] and [u for u in requests if not u.startswith("file:")] == []
    assert hits, "the offline search found nothing for 'symmetrical optimum'"
