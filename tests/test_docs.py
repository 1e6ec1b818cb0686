"""The API reference builds from the docstrings (docs/build_api.py), whole and clean."""

from __future__ import annotations

import html
import importlib.util
import re
import sys

import pytest

from tests.conftest import ROOT


def text_of(page: str) -> str:
    return re.sub(r"\s+", " ", html.unescape(re.sub(r"<[^>]+>", " ", page)))


@pytest.mark.timeout(300)
def test_the_api_reference_builds_a_page_per_module_with_real_signatures(tmp_path) -> None:
    spec = importlib.util.spec_from_file_location("build_api", ROOT / "docs" / "build_api.py")
    assert spec is not None and spec.loader is not None
    build_api = importlib.util.module_from_spec(spec)
    sys.modules["build_api"] = build_api
    spec.loader.exec_module(build_api)
    warnings = build_api.build(tmp_path)
    assert warnings == []  # every annotation resolves, every module imports
    for name in build_api.modules():
        assert (tmp_path / (name.replace(".", "/") + ".html")).is_file(), name
    assert len(build_api.modules()) > 60 and (tmp_path / "index.html").is_file()
    # A task reads as the function it is called as: its signature without the context,
    # its docstring, what it returns.
    page = text_of((tmp_path / "behaviors.html").read_text())
    squashed = page.replace(" ", "")
    assert (
        "defmove_to(robot:str,x:float,y:float,theta:float,timeout:float=0.0)->tdl.TaskCall:"
        in squashed
    )
    assert "Straight to (x, y) m with the heading held" in page
    # The one-call runner, from the package's front page.
    front = text_of((tmp_path / "syndicate.html").read_text())
    assert "defrun(tree:" in front.replace(" ", "") and "returns the run report" in front
