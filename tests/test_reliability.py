"""The fault-injection suite: every case of tests/fault_cases.py run against the command line, and
docs/reliability.md checked to be their rendering."""

from __future__ import annotations

import shlex
from pathlib import Path

import pytest
from fault_cases import CASES
from fault_support import ROOT, Case, Workspace, render

from cosim.cli import main


@pytest.mark.parametrize("case", CASES, ids=[case.id for case in CASES])
def test_a_fault_gives_its_exit_code_message_and_files(case: Case, tmp_path: Path, monkeypatch, capsys, request):
    reason = case.skip()
    if reason:
        pytest.skip(reason)
    monkeypatch.chdir(tmp_path)
    workspace = Workspace(tmp_path, request, monkeypatch)
    try:
        case.build(workspace)
        before = workspace.files()
        capsys.readouterr()
        command = workspace.command(case.command)
        if case.stdout is not None:
            out = ""
            code, err = case.run(tmp_path, command)
        else:
            try:
                code = main(shlex.split(command)[1:])
            except SystemExit as stop:  # argparse's own exits: --version, usage errors
                code = stop.code
            out, err = capsys.readouterr()
        assert code == case.exit, out + err
        assert case.message in out + err, out + err
        case.check(workspace, before, out + err)
    finally:
        workspace.cleanup()


def test_the_reliability_page_is_the_rendering_of_the_cases():
    page = ROOT / "docs" / "reliability.md"
    assert page.read_text() == render(CASES), "docs/reliability.md is stale: run .venv/bin/python tests/fault_cases.py"
