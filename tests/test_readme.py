"""The README's examples are run: its Python example, its console examples, its mission sketch."""

from __future__ import annotations

import re
import subprocess
import sys

import pytest

from conftest import REPO, run_cli

README = (REPO / "README.md").read_text()


def blocks(lang: str) -> list[str]:
    return re.findall(rf"```{lang}\n(.*?)```", README, flags=re.S)


def test_the_two_commands_are_in_the_readme_and_ci_runs_the_test_one():
    sh = blocks("sh")
    assert any("eaauvs run missions/default.yaml" in b for b in sh)
    test_command = next(b.strip() for b in sh if "pytest" in b)
    ci = (REPO / ".ci" / "run").read_text()
    assert test_command in ci.splitlines()


@pytest.mark.mission
def test_python_examples_run(tmp_path):
    code_blocks = blocks("python")
    assert len(code_blocks) == 2
    behaviour_example = next(b for b in code_blocks if "Behaviour" in b)
    agent_example = next(b for b in code_blocks if b is not behaviour_example)
    for name, code, start in (("agent", agent_example, "succeeded {"), ("behaviour", behaviour_example, "succeeded ")):
        script = tmp_path / f"{name}.py"
        script.write_text(code)
        proc = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=120,
                              cwd=tmp_path)
        assert proc.returncode == 0, proc.stderr
        assert proc.stdout.startswith(start), proc.stdout


@pytest.mark.mission
def test_console_examples_give_what_the_readme_shows():
    for block in blocks("console"):
        command, *expected = block.strip().splitlines()
        assert command.startswith("$ eaauvs ")
        proc = run_cli(*command[len("$ eaauvs "):].split())
        shown = (proc.stdout + proc.stderr).splitlines()
        for line in expected:
            if line.startswith("duration"):  # wall time differs from run to run; the rest is deterministic
                pattern = re.escape(line.split(" in ")[0]) + r" in [\d.]+ s wall \(x[\d.]+ real time\)"
                assert any(re.fullmatch(pattern, s) for s in shown), line
            else:
                assert line in shown, line


def test_mission_sketch_in_the_readme_is_a_valid_mission(tmp_path):
    sketch = next(b for b in blocks("yaml") if b.startswith("name: default"))
    path = tmp_path / "sketch.yaml"
    path.write_text(sketch)
    proc = run_cli("validate", str(path))
    assert proc.returncode == 0, proc.stderr
