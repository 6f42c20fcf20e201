"""``ddgc-bench clear`` end to end with the real physics: a run of two tiny scenes, its resume,
its defaults in ``--help``, and its one-line errors."""

from __future__ import annotations

import json

import pytest
from click.testing import CliRunner

from ddgc_bench.runner.clearance import load_episodes, summarise_episodes
from tests.cli._util import run
from tests.data._util import household_dataset


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    return household_dataset(tmp_path_factory.mktemp("clear-cli") / "ds", levels=(1, 2))


def _argv(dataset, out, *extra):
    return ["clear", "--method", "random", "--data", str(dataset), "--levels", "1,2", "--grasps", "4",
            "--out", str(out), *extra]


def test_clear_runs_resumes_and_prints_its_figures(dataset, tmp_path, capsys):
    out = tmp_path / "c"
    code, stdout, stderr = run(_argv(dataset, out), capsys)
    assert code == 0, stderr
    assert "2 scenes run now, 0 kept from before" in stdout
    fig = summarise_episodes(load_episodes(out))
    assert f"{100 * fig['clearance_rate']:.1f}" in stdout.split("clearance rate (%)")[1].splitlines()[0]
    assert f"{fig['removed']} of 3" in stdout and "objects removed" in stdout
    doc = json.loads((out / "clear.json").read_text())
    assert doc["config"]["levels"] == [1, 2] and doc["config"]["n_grasps"] == 4
    assert doc["config"]["budget_factor"] == 2.0 and doc["config"]["data"] == str(dataset.resolve())
    code, stdout, _ = run(_argv(dataset, out), capsys)
    assert code == 0 and "0 scenes run now, 2 kept from before" in stdout
    code, _, stderr = run(_argv(dataset, out, "--budget-factor", "1"), capsys)
    lines = stderr.strip().splitlines()
    assert code == 2 and len(lines) == 1 and "another configuration" in lines[0] and "budget_factor" in lines[0]


@pytest.mark.parametrize("extra,needle", [
    (["--levels", "4"], "no scenes of 4 objects (it holds 1 of 1 object, 1 of 2 objects)"),
    (["--levels", "x"], "--levels x"),
    (["--levels", "1", "--option", "nosuch=1"], "nosuch"),
])
def test_input_errors_are_one_line(dataset, tmp_path, capsys, extra, needle):
    argv = _argv(dataset, tmp_path / "o")
    argv = argv[:argv.index("--levels")] + argv[argv.index("--levels") + 2:] + extra
    code, stdout, stderr = run(argv, capsys)
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert code != 0 and len(lines) == 1 and lines[0].startswith("error: ") and needle in lines[0], stderr
    assert not (tmp_path / "o").exists()


def test_help_shows_the_defaults():
    from ddgc_bench.cli.main import cli

    text = " ".join(CliRunner().invoke(cli, ["clear", "--help"]).output.split())
    for default in ("[default: 2.0; x>0]", "[default: 100; x>=1]", "[default: 4]", "[default: 1; x>=1]",
                    "[default: results/clear-<method>-<set>]", "[default: exact]"):
        assert default in text, default
