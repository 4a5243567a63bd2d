"""The documentation site (``docs/conf.py``): every page in its navigation, and a broken internal link fails the build.

CI builds the real site with ``sphinx-build -W --keep-going``; these tests check the two
promises that build rests on without building it: the navigation names every page, and the
site's settings turn a link to a missing page or heading, and an ``Args:`` entry that the
signature lacks, into errors, while a link to a folder of results resolves.
"""

from __future__ import annotations

import importlib.util
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"


def _load(name: str):
    spec = importlib.util.spec_from_file_location(f"_site_{name}", DOCS / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _nav_pages(nav: dict[str, list[str]]) -> list[str]:
    entries = [entry for pages in nav.values() for entry in pages]
    return [entry.rpartition(" <")[2].rstrip(">") if " <" in entry else entry for entry in entries]


def test_the_navigation_names_every_page_once():
    conf = _load("conf")
    pages = _nav_pages(conf.NAV)
    on_disk = {p.relative_to(ROOT).with_suffix("").as_posix() for p in DOCS.rglob("*.md")}
    on_disk |= {Path(name).stem for name in conf.ROOT_PAGES if name != "README.md"}
    assert len(pages) == len(set(pages)), "a page is in the navigation twice"
    assert not on_disk - set(pages), f"pages not in docs/conf.py's NAV: {sorted(on_disk - set(pages))}"
    assert not set(pages) - on_disk, f"in docs/conf.py's NAV, no such page: {sorted(set(pages) - on_disk)}"
    assert conf.root_doc == "README"


def test_the_navigation_becomes_hidden_toctrees_from_the_root():
    site_pages = _load("site_pages")
    text = site_pages.toctrees({"Guide": ["Start <docs/guide/start>", "CONTRIBUTING"]})
    assert ":caption: Guide" in text and ":hidden:" in text
    assert "Start </docs/guide/start>" in text and "\n/CONTRIBUTING\n" in text


def test_a_folder_link_is_a_folder_under_docs(tmp_path):
    site_pages = _load("site_pages")
    (tmp_path / "docs" / "reproduction" / "figures").mkdir(parents=True)
    assert site_pages.folder_of(tmp_path, "REPRODUCTION", "docs/reproduction/") == "docs/reproduction"
    assert site_pages.folder_of(tmp_path, "docs/guide/x", "../reproduction/figures/") == "docs/reproduction/figures"
    assert site_pages.folder_of(tmp_path, "REPRODUCTION", "docs/reproduction/#top") == "docs/reproduction"
    assert site_pages.folder_of(tmp_path, "REPRODUCTION", "docs/absent/") is None
    assert site_pages.folder_of(tmp_path, "docs/guide/x", "../../tests/") is None  # not on the site


def test_a_broken_link_or_a_stale_argument_fails_the_build_and_a_folder_link_does_not(tmp_path):
    pytest.importorskip("myst_parser", reason="the docs extra (pip install -e '.[docs]') builds the site")
    pytest.importorskip("furo", reason="the docs extra (pip install -e '.[docs]') builds the site")
    # a site of two pages with the real configuration and extension, its navigation replaced
    (tmp_path / "docs" / "results").mkdir(parents=True)
    shutil.copy(DOCS / "site_pages.py", tmp_path / "docs")
    conf = (DOCS / "conf.py").read_text() + '\nNAV = site_nav = {"Pages": ["Other <docs/other>"]}\n'
    (tmp_path / "docs" / "conf.py").write_text(conf)
    (tmp_path / "docs" / "results" / "summary.csv").write_text("a,b\n1,2\n")
    stale = 'def f(a):\n    """F.\n\n    Args:\n        a: kept.\n        b: gone.\n    """\n'
    (tmp_path / "docs" / "stale_args.py").write_text(stale)  # importable: conf.py puts docs/ on the path
    (tmp_path / "docs" / "other.md").write_text(
        "# Other\n\n## A heading\n\nBack [home](../README.md).\n\n```{eval-rst}\n.. automodule:: stale_args\n```\n"
    )
    (tmp_path / "README.md").write_text(
        "# Home\n\n"
        "[a page](docs/other.md), [its heading](docs/other.md#a-heading), [results](docs/results/),\n"
        "[no page](docs/missing.md), [no heading](docs/other.md#no-such-heading).\n"
    )
    out = tmp_path / "site"
    build = subprocess.run(
        [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-c", "docs", ".", str(out)],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert build.returncode != 0, build.stderr
    warnings = [line for line in build.stderr.splitlines() if "WARNING" in line]
    assert len(warnings) == 3, build.stderr
    assert "docs/missing.md" in build.stderr and "no-such-heading" in build.stderr
    assert "stale_args.f: Args: names 'b', which the signature lacks" in build.stderr
    home = (out / "README.html").read_text()
    assert 'href="docs/results/index.html"' in home and 'href="docs/other.html#a-heading"' in home
    assert "summary.csv" in (out / "docs" / "results" / "index.html").read_text()
    assert (out / "docs" / "results" / "summary.csv").read_text() == "a,b\n1,2\n"
    assert "README.html" in (out / "index.html").read_text()
