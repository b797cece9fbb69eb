"""What the ``pcaimit`` command prints, without running a pipeline: the version, help with
defaults on every option, the run summary block, the comparison table fitted to a width."""

from __future__ import annotations

import argparse
import re
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest
from pcaimit_flows.cli import main
from pcaimit_flows.cli.compare_command import fitted_summary
from pcaimit_flows.cli.parser import build_parser, package_version
from pcaimit_flows.cli.run_command import aligned_block, summary

from pcaimit.__main__ import main as module_main


def test_version(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["--version"])
    assert exit_.value.code == 0
    assert capsys.readouterr().out.strip() == f"pcaimit {package_version()}"
    assert re.fullmatch(r"\d+\.\d+\.\d+.*", package_version())


def test_python_m_pcaimit_is_the_command(capsys):
    with pytest.raises(SystemExit):
        module_main(["--version"])
    assert capsys.readouterr().out.startswith("pcaimit ")


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    (action,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return dict(action.choices)


@pytest.mark.parametrize("command", ["run", "generate", "compare"])
def test_every_option_has_help_and_shows_its_default(command):
    sub = _subparsers(build_parser())[command]
    text = sub.format_help()
    flat = " ".join(text.split())
    for action in sub._actions:
        if action.dest == "help":
            continue
        assert action.help, f"{command} {action.option_strings}: no help text"
        if action.default not in (None, False):
            shown = (
                " ".join(map(str, action.default))
                if isinstance(action.default, list)
                else str(action.default)
            )
            assert f"(default: {shown})" in flat, (command, action.option_strings)
    # and the check can fail: an option without a default shows none
    assert "--db DB database .npz written by pcaimit run (default" not in flat


def test_run_defaults_are_the_evolution_config():
    from pcaimit.evolution import EvolutionConfig

    args = build_parser().parse_args(["run"])
    ev = EvolutionConfig()
    assert (args.max_generations, args.lam, args.radius) == (ev.max_generations, ev.lam, ev.radius)
    # the iterations depend on the method: left to EvolutionConfig, both named in the help
    assert args.max_iterations is None
    sub = _subparsers(build_parser())["run"]
    flat = " ".join(sub.format_help().split())
    thesis = EvolutionConfig(method="thesis").max_iterations
    assert f"(default: {ev.max_iterations} with --method pcaimit, {thesis} with" in flat


def test_aligned_block_pads_labels_and_wraps_values_under_their_column():
    text = aligned_block("[x] done", [("a", "1"), ("longer label", "word " * 30)], width=60)
    lines = text.splitlines()
    assert lines[0] == "[x] done"
    column = lines[1].index("1")
    assert lines[2].index("word") == column
    assert all(len(line) <= 60 for line in lines)
    assert len(lines) > 3 and all(line[:column].strip() == "" for line in lines[3:])


def test_run_summary_is_a_short_block():
    ev = SimpleNamespace(
        reports=[0] * 10,
        stop_reason="no change " * 12,
        population=SimpleNamespace(primitives=[0] * 34),
    )
    case = SimpleNamespace(
        case="table",
        evolution=ev,
        demos=[0] * 16,
        condition_sets=SimpleNamespace(n_reachable=19),
        database=SimpleNamespace(clusters=[0] * 9),
    )
    files = {"database.npz": Path("runs/table/database.npz"), "review.rrd": Path("r.rrd")}
    res = SimpleNamespace(
        case=case,
        files=files,
        states={"a": "Cached"},
        n_cached=1,
        run_id="abc",
        tracking_uri="sqlite:///m.db",
        online_ms=0.5,
    )
    lines = summary(res, 12.0, width=80).splitlines()
    assert lines[0] == "[table] done in 12.0 s"
    assert max(map(len, lines)) <= 80
    assert any(line.split()[:2] == ["demonstrations", "16"] for line in lines)


def test_comparison_table_fits_the_width():
    idx = pd.MultiIndex.from_product(
        [["Sshape", "WShape"], ["pcaimit", "DMP", "ProMP"]], names=["shape", "method"]
    )
    cols = [f"metric_{k}_of_some_length" for k in range(10)]
    frame = pd.DataFrame(np.arange(60.0).reshape(6, 10), index=idx, columns=cols)
    for width in (60, 100):
        assert max(map(len, fitted_summary(frame, width).splitlines())) <= width
    # and the check can fail: unwrapped, the table is wider
    assert max(map(len, frame.to_string().splitlines())) > 100
