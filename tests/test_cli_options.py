"""The command line's options: help on every one, defaults from the config dataclasses, one list syntax, and
--version meaning the table folder in every subcommand."""

import argparse
from dataclasses import replace

import pytest

from einet.benchmark.config import SplitConfig
from einet.cli import build_parser, main
from einet.cli.benchmark import SPLIT_HELP
from einet.cli.options import config_from_args
from einet.cli.train import TRAIN_HELP
from einet.train.config import TrainConfig


def subcommand_parsers(parser, path=()):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from subcommand_parsers(sub, path + (name,))
    if path:
        yield path, parser


def test_every_option_of_every_subcommand_has_help():
    missing = [f"{' '.join(path)} {action.option_strings[0]}" for path, parser in subcommand_parsers(build_parser())
               for action in parser._actions if action.option_strings and not action.help]
    assert not missing, missing


def parse(*argv):
    return build_parser().parse_args(list(argv))


def test_defaults_come_from_the_configs():
    args = parse("train", "--dataroot", "d", "--split", "s", "--cache", "c", "--out", "o")
    assert config_from_args(TrainConfig, args, TRAIN_HELP) == TrainConfig()
    args = parse("benchmark", "build", "--dataroot", "d", "--out", "o")
    assert config_from_args(SplitConfig, args, SPLIT_HELP) == SplitConfig()
    from einet.experiments.budgets import BUDGETS

    args = parse("experiments")
    assert args.budget == "study" and args.budget in BUDGETS and args.overrides == []


def test_lists_are_comma_separated_and_booleans_switch_both_ways():
    args = parse("train", "--dataroot", "d", "--split", "s", "--cache", "c", "--out", "o",
                 "--locations", "boston-seaport,singapore-onenorth", "--no-validate", "--no-amp")
    cfg = config_from_args(TrainConfig, args, TRAIN_HELP)
    assert cfg.locations == ("boston-seaport", "singapore-onenorth") and not cfg.validate and not cfg.amp
    args = parse("benchmark", "build", "--dataroot", "d", "--out", "o", "--locations", "boston-seaport")
    assert args.locations == ("boston-seaport",)
    assert parse("benchmark", "evaluate", "--split", "s", "--descriptors", "x.npz", "--n", "1,3").n == (1, 3)
    with pytest.raises(SystemExit):
        parse("benchmark", "evaluate", "--split", "s", "--descriptors", "x.npz", "--n", "1,x")


def test_condition_weights_reach_the_training_config():
    from einet.cli.train import condition_weights
    from einet.errors import EINetError

    args = parse("train", "--dataroot", "d", "--split", "s", "--cache", "c", "--out", "o",
                 "--condition-weights", "night=4,rain=2")
    cfg = config_from_args(TrainConfig, args, TRAIN_HELP, condition_weights=condition_weights(args.condition_weights))
    assert cfg.condition_weights == {"night": 4.0, "rain": 2.0}
    with pytest.raises(EINetError, match="expected COND=WEIGHT"):
        condition_weights(("night:4",))
    with pytest.raises(EINetError, match="condition_weights"):
        replace(cfg, condition_weights=condition_weights(("dusk=2",)))


def test_version_is_the_table_folder_and_is_inferred(micro_world, tmp_path, capsys):
    with pytest.raises(SystemExit):
        main(["-V"])
    assert "einet" in capsys.readouterr().out  # the program's version: -V, never --version
    with pytest.raises(SystemExit):
        main(["--version"])  # not an option of `einet` itself
    assert main(["info", "--dataroot", str(micro_world)]) == 0  # its only v1.0-* folder
    assert main(["info", "--dataroot", str(micro_world), "--version", "v1.0-mini"]) == 2
    assert "v1.0-mini" in capsys.readouterr().err
    (tmp_path / "v1.0-a").mkdir()
    (tmp_path / "v1.0-b").mkdir()
    assert main(["info", "--dataroot", str(tmp_path)]) == 2
    assert "several table folders (v1.0-a, v1.0-b)" in capsys.readouterr().err


def test_the_parser_does_not_import_torch():
    """`einet --help` and every subcommand's parser stay quick: torch loads only when a command needs it."""
    import subprocess
    import sys

    code = "import sys; from einet.cli import build_parser; build_parser(); print('torch' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True).stdout.strip() == "False"


def test_model_overrides_are_parsed_and_checked():
    from einet.cli.options import parse_overrides
    from einet.errors import EINetError
    from einet.models import create_model

    assert parse_overrides(["column_pool=2", "cvt_grid=[2, 3]", "encoder=resnet10", "appearance=false"]) == {
        "column_pool": 2, "cvt_grid": (2, 3), "encoder": "resnet10", "appearance": False}
    with pytest.raises(EINetError, match="expected KEY=VALUE"):
        parse_overrides(["column_pool"])
    with pytest.raises(EINetError, match=r"unknown EINet config key\(s\) \['colum_pool'\]"):
        create_model("einet", preset="tiny", **parse_overrides(["colum_pool=2"]))


def _options(action) -> list[str]:
    return [o for o in action.option_strings if o.startswith("--")]


def every_action():
    for path, parser in subcommand_parsers(build_parser()):
        for action in parser._actions:
            if not isinstance(action, argparse._SubParsersAction | argparse._HelpAction):
                yield " ".join(path), action


def test_one_vocabulary_over_every_subcommand():
    """The same word for the same thing everywhere (docs/architecture.md, "The command line")."""
    broken = []
    for where, action in every_action():
        names = _options(action)
        if not names:  # positionals: only `einet model summary NAME`
            if (where, action.dest) != ("model summary", "name"):
                broken.append(f"{where}: positional {action.dest}")
            continue
        name = names[0]
        rules = {
            "a query set is --queries": action.dest == "query_set" and name != "--queries",
            "KEY=VALUE config changes are --override": action.metavar == "KEY=VALUE" and name not in (
                "--override", "--index-option"),
            "a map folder is --map": action.dest == "map" and name != "--map",
            "outputs are --out": name in ("--png", "--output", "--dir", "--set"),
            "--workers defaults to -1": name == "--workers" and action.default != -1,
            # -1 is "one per core" for every count of processes
            "--jobs defaults to -1": name == "--jobs" and action.default != -1,
            "--version is the table folder": name == "--version" and action.dest != "version",
            # --out is a folder in every command (a command that writes one file names it inside: OUT/<token>.png).
            "--out is a folder": name == "--out" and "folder" not in str(action.help),
            # argparse shows an option's value as its field's name unless told otherwise (--positives N_POSITIVES)
            "no field name for a value": action.nargs != 0 and not action.choices and action.metavar is None
            and action.dest != name[2:].replace("-", "_"),
        }
        broken += [f"{where} {name}: {rule}" for rule, bad in rules.items() if bad]
    assert not broken, broken


def test_help_says_each_default_once_and_presets_come_from_the_registry(capsys):
    from einet.models import list_models, model_class

    presets = {p for m in list_models() for p in model_class(m).presets}
    for where, action in every_action():
        text = action.help % {} if action.help and "%" not in str(action.help) else str(action.help)
        assert text.count("default") <= 1, f"{where} {action.option_strings}: {text}"
        if action.dest == "preset" and where != "synth":  # synth's presets are worlds
            assert all(p in text for p in presets) and "einet" in text, f"{where}: {text}"


def test_the_same_option_has_the_same_default_everywhere():
    defaults: dict[str, set] = {}
    for _, action in every_action():
        for name in _options(action):
            defaults.setdefault(name, set()).add(repr(action.default))
    for name in ("--workers", "--jobs", "--seeds", "--validate", "--quiet", "--seed", "--epochs", "--lr"):
        assert len(defaults.get(name, ())) <= 1, f"{name}: defaults {defaults[name]}"
