"""docs/config_reference.md is generated from the schema and committed: it must be current, document
every key of the schema once per section and every key that any shipped config uses."""

from __future__ import annotations

import contextlib
import io
import re
import tomllib
from pathlib import Path

import pytest

from warp_sph.cli import main
from warp_sph.config import Tables
from warp_sph.config_reference import check_text, generate, sections
from warp_sph.scenes import SCENES
from warp_sph.schema import Check, at_least, describe, greater_than, in_range, increasing, positive

REPO = Path(__file__).resolve().parents[2]
REFERENCE = REPO / "docs" / "config_reference.md"
KEY_ROW = re.compile(r"^\| `([^`]+)` \|")


def parse_reference(text: str) -> dict[str | None, list[str]]:
    """Section -> the keys of its table rows; sections are the common tables (None) and the scene types."""
    keys: dict[str | None, list[str]] = {None: []}
    current = None
    for line in text.splitlines():
        heading = re.match(r'^### scene\.type = "(\w+)"$', line)
        if heading:
            current = heading.group(1)
            keys[current] = []
        elif line.startswith("## "):
            current = None
        match = KEY_ROW.match(line)
        if match:
            keys[current].append(match.group(1))
    return keys


def flat_keys(data: dict, prefix: str = "") -> list[str]:
    out = []
    for key, value in data.items():
        dotted = f"{prefix}.{key}" if prefix else key
        out.append(dotted)
        if isinstance(value, dict):
            out += flat_keys(value, dotted)
    return out


def test_committed_reference_is_generated_from_the_schema():
    assert REFERENCE.is_file(), "docs/config_reference.md is missing: run `warp-sph docs`"
    assert REFERENCE.read_text(encoding="utf-8") == generate(), (
        "docs/config_reference.md differs from the config schema: run `warp-sph docs` and commit the result"
    )


def test_every_schema_key_documented_once_per_section():
    documented = parse_reference(generate())
    common = [r["key"] for r in describe(Tables) if "." in r["key"]]  # top-level tables are headings
    assert sorted(documented[None]) == sorted(common + ["scene.type"])
    assert len(documented[None]) == len(set(documented[None]))
    tops = {r["key"] for r in describe(Tables) if "." not in r["key"]}
    text = generate()
    for top in tops:
        assert f"\n## {top}\n" in text
    assert set(documented) - {None} == set(SCENES)
    for name, scene in SCENES.items():
        # scene.type, the tag that selects the scene's table, is documented once above the sections.
        expected = [r["key"] for r in describe(scene.config_class, "scene") if r["key"] != "scene.type"]
        assert documented[name] == expected, name


def test_rows_carry_type_default_unit_allowed_and_doc():
    rows = {line.split(" | ")[0][3:-1]: [c.strip() for c in line.strip("|").split(" | ")]
            for line in generate().splitlines() if KEY_ROW.match(line) and "scene" not in line}
    assert rows["time.t_end"][1:] == ["float", "required", "time", "> 0", "end time of the run"]
    assert rows["eos.gamma"][1:5] == ["float", "`1.6666666666666667`", "", "> 1.0"]
    assert rows["smoothing.kernel"][2] == '`"cubic_spline"`' and rows["smoothing.kernel"][4].startswith("one of `\"cubic_spline\"`")
    assert rows["time.cfl"][4] == "in (0.0, 10.0]"
    assert rows["smoothing.h"][2] == "unset"
    assert rows["physics.viscosity"][1:3] == ["table", "unset"]
    riemann = [line for line in generate().split('### scene.type = "riemann_1d"')[1].split("###")[0].splitlines()
               if line.startswith("| `scene.domain`")]
    assert riemann == ["| `scene.domain` | list of 2 floats | `[0.0, 1.0]` | length | strictly increasing "
                       "| [x_min, x_max] of the live particles |"]


def test_check_text():
    assert check_text(positive) == "> 0"
    assert check_text(at_least(1)) == ">= 1"
    assert check_text(greater_than(1.0)) == "> 1.0"
    assert check_text(in_range(0.0, 0.1, lo_open=True)) == "in (0.0, 0.1]"
    assert check_text(increasing) == "strictly increasing"
    power_of_two = Check("a power of two", lambda n: n > 0 and n & (n - 1) == 0)
    assert check_text(power_of_two) == "a power of two"
    assert power_of_two(8) is None and power_of_two(6) == "must be a power of two"
    assert check_text(None) == ""


@pytest.mark.parametrize("config", sorted(p.name for p in (REPO / "configs").glob("*.toml")))
def test_every_key_of_the_shipped_configs_is_documented(config):
    data = tomllib.loads((REPO / "configs" / config).read_text(encoding="utf-8"))
    documented = parse_reference(REFERENCE.read_text(encoding="utf-8"))
    scene_type = data["scene"]["type"]
    assert scene_type in documented, f"{config}: scene type {scene_type!r} has no section"
    tables = {r["key"] for r in describe(Tables) if "." not in r["key"]}
    for key in flat_keys(data):
        if key in tables or key == "scene":
            continue  # sections, not rows
        section = scene_type if key.startswith("scene.") and key != "scene.type" else None
        assert key in documented[section], f"{config}: key {key!r} is not in docs/config_reference.md"


def test_sections_cover_scenes_and_tables():
    titles = [(s["title"], s["scene_type"]) for s in sections()]
    assert [t for t, s in titles if s is None] == [r["key"] for r in describe(Tables) if "." not in r["key"]]
    assert [s for _, s in titles if s is not None] == list(SCENES)


def test_cli_docs_writes_and_checks(tmp_path, monkeypatch):
    target = tmp_path / "ref.md"
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(["docs", "--out", str(target)]) == 0
    assert target.read_text(encoding="utf-8") == generate()
    with contextlib.redirect_stdout(io.StringIO()):
        assert main(["docs", "--out", str(target), "--check"]) == 0
    target.write_text("stale\n", encoding="utf-8")
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()) as err:
        assert main(["docs", "--out", str(target), "--check"]) == 1
    assert "warp-sph docs" in err.getvalue()
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        assert main(["docs", "--out", "-"]) == 0
    assert printed.getvalue() == generate()
    # The default target is docs/config_reference.md under the current directory.
    monkeypatch.chdir(tmp_path)
    with contextlib.redirect_stdout(io.StringIO()):
        assert main(["docs"]) == 0
    assert (tmp_path / "docs" / "config_reference.md").read_text(encoding="utf-8") == generate()
