"""Every relative link and every repository path that README.md, docs/*.md and the RESULTS files name
exists in the repository."""

from __future__ import annotations

import re
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PAGES = sorted([REPO / "README.md", *(REPO / "docs").glob("*.md"),
                REPO / "validation" / "RESULTS.md", REPO / "benchmarks" / "RESULTS.md"])

# [text](target) and ![alt](target); the target ends at the first space or ')'.
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)[^)]*\)")
INLINE_CODE = re.compile(r"`([^`\n]+)`")
FENCED_CODE = re.compile(r"^```[^\n]*\n(.*?)^```", re.S | re.M)
TOP = ("warp_sph", "configs", "benchmarks", "validation", "docs", "tests", ".ci")
# Subpackages of warp_sph that the pages also name without the package folder (`physics/gradient.py`).
PACKAGE = ("physics", "scenes", "analysis", "io", "smoothing", "parallel")
PATH = re.compile(r"(?<![\w./-])((?:%s)/[\w./-]*\w)" % "|".join(re.escape(t) for t in TOP + PACKAGE))


def links(text: str) -> list[str]:
    """Relative link targets, without their #anchor."""
    out = []
    for target in LINK.findall(text):
        if re.match(r"^[a-z][a-z0-9+.-]*:", target) or target.startswith("#"):
            continue  # https:, mailto:, an anchor in the same page
        out.append(target.split("#")[0])
    return out


def code_paths(text: str) -> list[str]:
    """Repository paths inside inline code and fenced blocks (`configs/sod.toml`, `python
    benchmarks/throughput.py --sizes ...`), without a pytest node id (`::test_name`)."""
    code = INLINE_CODE.findall(FENCED_CODE.sub("", text)) + FENCED_CODE.findall(text)
    return [match.split("::")[0] for chunk in code for match in PATH.findall(chunk)]


def missing(page: Path) -> list[str]:
    text = page.read_text(encoding="utf-8")
    dead = [f"link {t}" for t in links(text) if not (page.parent / t).exists()]
    for path in code_paths(text):
        roots = [REPO / path] + ([REPO / "warp_sph" / path] if path.split("/")[0] in PACKAGE else [])
        if not any(root.exists() for root in roots):
            dead.append(f"path {path}")
    return dead


def test_the_check_finds_what_it_looks_for(tmp_path):
    page = tmp_path / "page.md"
    page.write_text("See [the guide](user-guide.md#run), ![a picture](images/none.png), "
                    "[upstream](https://github.com/NVIDIA/warp), [here](#quick-start),\n"
                    "`python benchmarks/no_such_script.py --device cpu`, `tests/run/test_none.py::test_x`,\n"
                    "`physics/no_such_term.py`, `configs/sod.toml` and\n```bash\nwarp-sph run configs/none.toml\n```\n")
    assert links(page.read_text()) == ["user-guide.md", "images/none.png"]
    assert missing(page) == ["link user-guide.md", "link images/none.png", "path benchmarks/no_such_script.py",
                             "path tests/run/test_none.py", "path physics/no_such_term.py", "path configs/none.toml"]
    assert len(PAGES) >= 6 and REPO / "README.md" in PAGES


def test_pages_name_only_files_that_exist():
    dead = {str(page.relative_to(REPO)): found for page in PAGES if (found := missing(page))}
    assert not dead, dead
