"""MkDocs hooks (mkdocs.yml `hooks:`): the pages that live outside docs/ join the site, and links between
repository files become links between site pages.

The Markdown files are written to be read on a repository browser, where `../validation/RESULTS.md`
from docs/ is a file next door and `#scenetype--riemann_1d` is GitHub's anchor of the heading
`### scene.type = "riemann_1d"` (the headings get the same ids here, see `slugify`). The site is
built from docs/ alone, so this hook adds README.md and the two RESULTS files as pages (`readme.md`,
`results/validation.md`, `results/benchmarks.md`) and rewrites every relative link by where it
points in the repository: docs/X becomes X, the added files their page. A link to anything else is
left alone, and `mkdocs build --strict` fails on it.
"""

from __future__ import annotations

import posixpath
import re
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
EXTERNAL = {"README.md": "readme.md", "validation/RESULTS.md": "results/validation.md",
            "benchmarks/RESULTS.md": "results/benchmarks.md"}
"""Repository path -> its page in the site."""

# [text](target) and ![alt](target), as tests/test_docs_links.py finds them; not inside code.
LINK = re.compile(r"(!?\[[^\]]*\]\()([^)\s]+)([^)]*\))")
FENCED_CODE = re.compile(r"^```[^\n]*\n.*?^```[^\n]*$", re.S | re.M)


def repository_path(page_uri: str) -> str:
    """The repository path of a site page (its source file)."""
    for repo_path, uri in EXTERNAL.items():
        if uri == page_uri:
            return repo_path
    return f"docs/{page_uri}"


def site_uri(repo_path: str) -> str | None:
    """The site file of a repository path, or None (not part of the site)."""
    if repo_path in EXTERNAL:
        return EXTERNAL[repo_path]
    if repo_path.startswith("docs/"):
        return repo_path[len("docs/"):]
    return None


def rewrite_links(markdown: str, page_uri: str) -> str:
    """Relative links of the page at `page_uri` pointed at the site's files (fenced code untouched)."""
    source = repository_path(page_uri)

    def one(match: re.Match) -> str:
        target = match.group(2)
        if re.match(r"^[a-z][a-z0-9+.-]*:", target) or target.startswith("#"):
            return match.group(0)
        path, hash_, anchor = target.partition("#")
        repo_path = posixpath.normpath(posixpath.join(posixpath.dirname(source), path))
        uri = site_uri(repo_path)
        if uri is None:
            return match.group(0)
        relative = posixpath.relpath(uri, posixpath.dirname(page_uri) or ".")
        return f"{match.group(1)}{relative}{hash_}{anchor}{match.group(3)}"

    pieces, last = [], 0
    for block in FENCED_CODE.finditer(markdown):
        pieces.append(LINK.sub(one, markdown[last:block.start()]))
        pieces.append(block.group(0))
        last = block.end()
    pieces.append(LINK.sub(one, markdown[last:]))
    return "".join(pieces)


def slugify(value: str, separator: str = "-") -> str:
    """A heading's anchor as GitHub makes it (the links in the pages are written against those): lower
    case, punctuation other than - and _ dropped, each space a hyphen (Python-Markdown's own slugify
    would also fold runs of hyphens)."""
    import html

    text = html.unescape(re.sub(r"<[^>]+>", "", value)).strip().lower()
    return re.sub(r"[^\w\- ]", "", text).replace(" ", separator)


def on_config(config):
    config.mdx_configs.setdefault("toc", {})["slugify"] = slugify
    return config


def on_files(files, config):
    from mkdocs.structure.files import File

    for repo_path, uri in EXTERNAL.items():
        files.append(File.generated(config, uri, abs_src_path=str(REPO / repo_path)))
    return files


def on_page_markdown(markdown, page, config, files):
    return rewrite_links(markdown, page.file.src_uri)
