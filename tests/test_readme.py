"""The README as a newcomer reads it: its status table matches the committed results, it carries no
history (hashes, issue numbers, dates) and no long paragraph, and its Python blocks run."""

from __future__ import annotations

import importlib.util
import re
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"


def load_tool(name: str):
    spec = importlib.util.spec_from_file_location(name, ROOT / "tools" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def python_blocks(text: str) -> list[str]:
    return re.findall(r"^```python\n(.*?)^```$", text, flags=re.S | re.M)


def prose_paragraphs(text: str) -> list[list[str]]:
    """Paragraphs and list items, outside code blocks, tables, indented blocks and HTML comments."""
    text = re.sub(r"^```.*?^```$", "", text, flags=re.S | re.M)
    paragraphs: list[list[str]] = []
    current: list[str] = []
    for line in text.splitlines() + [""]:
        starts_item = re.match(r"\s*([-*]|\d+\.) ", line) is not None
        skipped = line.startswith(("    ", "|", "<!--", "#", ">")) or not line.strip()
        if skipped or starts_item:
            if current:
                paragraphs.append(current)
            current = [] if skipped else [line]
        else:
            current.append(line)
    return paragraphs


def test_status_table_is_generated_from_the_results():
    tool = load_tool("status_table")
    text = README.read_text()
    assert tool.replace_block(text, tool.render()) == text, "run python tools/status_table.py --write"


def test_status_table_check_fails_on_a_stale_table(tmp_path):
    tool = load_tool("status_table")
    stale = tool.replace_block(README.read_text(), tool.render().replace("**0.82**", "**0.99**", 1))
    assert stale != README.read_text()
    assert "PRIVILEGED" in tool.render()  # the oracle's column says what it is


def test_it_opens_with_make_run_then_make_test():
    commands = [line.split("#")[0].strip() for line in README.read_text().splitlines() if line.startswith("    make")]
    assert commands[:2] == ["make run", "make test"]
    head = README.read_text().split("## ")[0]
    assert "make run" in head and "make test" in head


def test_no_history_in_the_readme():
    text = README.read_text()
    hashes = [w for w in re.findall(r"\b[0-9a-f]{7,40}\b", text) if re.search(r"\d", w) and re.search(r"[a-f]", w)]
    assert hashes == []
    assert re.findall(r"\b(?:issue|issues|PR) #?\d+|#\d+\b", text, flags=re.I) == []
    assert re.findall(r"\b20\d\d-\d\d-\d\d\b", text) == []


def test_no_paragraph_over_eight_lines():
    long = [p for p in prose_paragraphs(README.read_text()) if len(p) > 8]
    assert long == [], long
    # The splitter sees a paragraph of nine lines as one.
    assert [len(p) for p in prose_paragraphs("a\n" * 9 + "\n- b\n  c\n")] == [9, 2]


def test_the_cpu_sizes_the_readme_gives_are_the_presets():
    from dcct.train.config import CPU_STEPS, preset

    config = preset("cpu", "reach", "dcct")
    text = README.read_text()
    assert f"{config.image_size} px" in text and f"{config.crop_size} px" in text
    assert f"{CPU_STEPS['reach'] // 1000}K steps" in text


@pytest.mark.slow
def test_the_python_blocks_run_on_a_tiny_exported_run(tmp_path, monkeypatch, capsys):
    sys.path.insert(0, str(ROOT / "tests" / "train"))
    from tiny_runs import record_demo_file, tiny

    from dcct.cli import main

    run = tmp_path / "runs" / "reach-dcct-cpu"
    demos = record_demo_file(tmp_path)
    assert main(tiny(demos, "--method", "dcct", "--steps", "100", "--out", str(run))) == 0
    assert main(["export", str(run)]) == 0
    blocks = python_blocks(README.read_text())
    assert blocks and "dcct.load_policy" in blocks[-1] and "env.step" in blocks[-1]
    monkeypatch.chdir(tmp_path)
    capsys.readouterr()
    for block in blocks:
        exec(compile(block, str(README), "exec"), {"__name__": "readme"})
    assert re.fullmatch(r"success: (True|False)\n", capsys.readouterr().out)
