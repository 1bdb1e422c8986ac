"""The documentation site (mkdocs.yml over docs/, the API page from docstrings by mkdocstrings) builds
with warnings as errors: a dead link, a missing anchor, a page left out of the navigation or an API
name that no longer resolves fails CI. mkdocs comes with the test extra; without it the test skips."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def site_hooks():
    spec = importlib.util.spec_from_file_location("site_hooks", REPO / "docs" / "site_hooks.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_link_rewriting_maps_repository_paths_to_site_pages():
    hooks = site_hooks()
    rewrite_links, slugify = hooks.rewrite_links, hooks.slugify

    page = "See [results](../validation/RESULTS.md#sod), [the README](../README.md#install), [x](user-guide.md)."
    assert rewrite_links(page, "index.md") == ("See [results](results/validation.md#sod), "
                                               "[the README](readme.md#install), [x](user-guide.md).")
    readme = ("![kh](docs/images/kh.png) [guide](docs/user-guide.md) [bench](benchmarks/RESULTS.md)\n"
              "```\n[a](docs/b.md)\n```")
    assert rewrite_links(readme, "readme.md") == ("![kh](images/kh.png) [guide](user-guide.md) "
                                                  "[bench](results/benchmarks.md)\n```\n[a](docs/b.md)\n```")
    assert rewrite_links("![p](../docs/images/p.png)", "results/validation.md") == "![p](../images/p.png)"
    assert rewrite_links("[c](../configs/sod.toml) [w](https://x.org/a.md)", "index.md") == (
        "[c](../configs/sod.toml) [w](https://x.org/a.md)")  # not in the site: left for the strict build to report
    assert slugify('scene.type = "riemann_1d"') == "scenetype--riemann_1d"  # GitHub's anchor


def test_the_site_builds_with_warnings_as_errors(tmp_path):
    pytest.importorskip("mkdocs")
    pytest.importorskip("mkdocstrings")
    command = [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(tmp_path / "site")]
    result = subprocess.run(command, cwd=REPO, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout + result.stderr
    site = tmp_path / "site"
    for page in ("index", "user-guide", "config_reference", "validation", "performance", "api", "readme",
                 "results/validation", "results/benchmarks"):
        assert (site / f"{page}.html").is_file(), page
    api = (site / "api.html").read_text(encoding="utf-8")
    assert "Simulation" in api and "read_run" in api and "load_config" in api
