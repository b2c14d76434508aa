"""docs/python.md's example, run block by block on the small demo database (CTest fixture
demo_database) as `geneatlas-demo/demo.db`: it must run and write its figure."""
import os
import re

import pytest

DOC = os.path.join(os.path.dirname(__file__), "..", "..", "docs", "python.md")
DEMO_DB = os.environ["GENEATLAS_DEMO_DB"]


def test_the_example_runs_and_draws_its_figure(tmp_path, monkeypatch, capsys):
    if not os.path.exists(DEMO_DB):
        pytest.skip(f"{DEMO_DB} is missing (CTest fixture demo_database)")
    pytest.importorskip("matplotlib")
    with open(DOC) as f:
        blocks = re.findall(r"```python\n(.*?)```", f.read(), re.S)
    assert len(blocks) >= 4
    os.symlink(os.path.dirname(os.path.abspath(DEMO_DB)), tmp_path / "geneatlas-demo")
    monkeypatch.chdir(tmp_path)
    scope = {}
    for block in blocks:
        exec(compile(block, DOC, "exec"), scope)
    assert (tmp_path / "python_example.png").stat().st_size > 10000
    printed = capsys.readouterr().out
    assert re.search(r"^1 gene\d+ ", printed, re.M), printed  # the ranking
