# Every ```python block of docs/python.md runs, in order, in one namespace, in an empty folder.

import os
import pathlib
import re

import pytest

DOC = pathlib.Path(__file__).resolve().parents[2] / "docs" / "python.md"
BLOCKS = re.findall(r"^```python\n(.*?)^```", DOC.read_text(), re.S | re.M)


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    """The namespace the blocks share, run in a folder of their own."""
    folder = tmp_path_factory.mktemp("docs")
    previous = os.getcwd()
    os.chdir(folder)
    try:
        yield {"__name__": "docs_python"}
    finally:
        os.chdir(previous)


def test_the_document_has_its_snippets():
    assert len(BLOCKS) >= 8
    assert any("matplotlib" in b for b in BLOCKS)


@pytest.mark.parametrize("number", range(len(BLOCKS)), ids=lambda n: f"block{n + 1}")
def test_snippet_runs(session, number):
    block = BLOCKS[number]
    exec(compile(block, f"{DOC}:block{number + 1}", "exec"), session)
    if "matplotlib" in block:
        # The plotting snippet guards itself: a figure where matplotlib is, none elsewhere.
        try:
            import matplotlib  # noqa: F401
        except ImportError:
            assert not os.path.exists("slices.png")
        else:
            assert os.path.getsize("slices.png") > 0
