"""README's test command is exactly what CI runs."""

import re

from conftest import REPO


def test_ci_runs_readme_test_command():
    readme = (REPO / "README.md").read_text()
    blocks = re.findall(r"```bash\n(.*?)\n```", readme, flags=re.S)
    test_commands = [b.strip() for b in blocks if "pytest" in b]
    assert len(test_commands) == 1, "README must hold exactly one test command"
    ci_lines = [line.strip() for line in (REPO / ".ci" / "run").read_text().splitlines()
                if line.strip() and not line.lstrip().startswith("#")]
    assert test_commands[0] in ci_lines


def test_readme_run_command_uses_shipped_config():
    readme = (REPO / "README.md").read_text()
    run = [b for b in re.findall(r"```bash\n(.*?)\n```", readme, flags=re.S) if "warp-sph run" in b]
    assert run, "README must hold the run command"
    config = re.search(r"warp-sph run (\S+)", run[0]).group(1)
    assert (REPO / config).is_file()
