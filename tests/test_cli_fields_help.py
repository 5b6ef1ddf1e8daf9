"""``--help`` lists every command's KEY=VALUE fields from the config classes (their docs, their defaults)."""

from __future__ import annotations

from dataclasses import dataclass

import pytest
from typer.testing import CliRunner

from beast._config import ConfigMixin, bounded, field_docs, fields_help
from beast.cli import app
from beast.envs.evaluation import EvalProtocol
from beast.experiments.compare import CompareSettings
from beast.experiments.inference import InferenceBenchSettings
from beast.policies import POLICIES
from beast.tokenizer_registry import TOKENIZERS, TokenizerSpec, register_tokenizer
from beast.training.config import TrainConfig


def _help(*args: str) -> str:
    result = CliRunner().invoke(app, [*args, "--help"], env={"COLUMNS": "200"})
    assert result.exit_code == 0, result.output
    return result.output


CONFIGS = [TrainConfig, EvalProtocol, CompareSettings, InferenceBenchSettings]
CONFIGS += [spec.config_class for spec in POLICIES.values()]
CONFIGS += [TOKENIZERS[name].tokenizer_class.config_class for name in TOKENIZERS]


@pytest.mark.parametrize("config_class", CONFIGS, ids=lambda c: c.__name__)
def test_every_field_of_the_shipped_configs_is_documented(config_class):
    missing = [name for name, doc in field_docs(config_class).items() if not doc]
    assert not missing, f"{config_class.__name__}: no `name: text` entry in the docstring for {missing}"


def test_field_docs_reads_names_over_two_lines_and_the_bases():
    @dataclass
    class Base(ConfigMixin):
        """Base.

        Args:
            width: how wide, in cells.
        """

        width: int = 2

    @dataclass
    class Child(Base):
        """Child.

        Network
            depth, heads,
                dropout: the transformer.
            gain: scale of the output. More
                text on the next line.
        """

        depth: int = 1
        heads: int = 1
        dropout: float = 0.0
        gain: float = 1.0

    docs = field_docs(Child)
    net = "the transformer."
    assert docs == {"width": "how wide, in cells.", "depth": net, "heads": net, "dropout": net,
                    "gain": "scale of the output. More text on the next line."}  # fmt: skip
    assert fields_help({"net": Child}, exclude=("width",), defaults={"gain": 3}) == [
        "  net.depth = 1  the transformer", "  net.heads = 1  the transformer",
        "  net.dropout = 0.0  the transformer", "  net.gain = 3  scale of the output",
    ]  # fmt: skip


@pytest.mark.parametrize(
    ("command", "expected"),
    [
        (("train",), ["train.steps = 100000", "train.lr = 1e-05", "policy.chunk_size = 100",
                      "policy.tokenizer.num_basis = 10", "policy.tokenizer.scale = 10.0",
                      "policy.tokenizer.vocab_size = 256  Bins per DoF"]),
        (("eval",), ["protocol.replan_every = null", "protocol.strategy = naive"]),
        (("compare",), ["compare.stride", "beast.num_basis = 10", "fast.scale = 10.0", "binning.vocab_size = 256"]),
        (("bench-inference",), ["bench.repeats = 10", "bench.batch_size = 1"]),
    ],
)  # fmt: skip
def test_help_lists_the_key_value_fields_with_defaults_and_docs(command, expected):
    text = _help(*command)
    for line in expected:
        assert line in text, f"{line!r} not in `beast {' '.join(command)} --help`"


def test_policies_fields_lists_one_policys_config_and_its_tokenizer_defaults():
    result = CliRunner().invoke(app, ["policies", "--fields", "beast-d"], env={"COLUMNS": "200"})
    assert result.exit_code == 0, result.output
    assert "policy.decoding = parallel" in result.output
    assert "policy.tokenizer.num_basis = 15" in result.output  # BEAST-D's own starting value, not the registry's 10
    assert "policy.d_model = 256" in result.output
    bad = CliRunner().invoke(app, ["policies", "--fields", "nope"])
    assert bad.exit_code == 2 and "`--fields` expected one of" in bad.output


def test_a_users_tokenizer_gets_its_settings_in_every_help_without_edits_elsewhere():
    @dataclass(frozen=True)
    class StepsConfig(ConfigMixin):
        """A user's tokenizer.

        Args:
            action_dim, seq_len: the chunk's shape.
            levels: rounding levels per value.
        """

        action_dim: int = bounded(1, ge=1)
        seq_len: int = bounded(1, ge=1)
        levels: int = bounded(32, ge=2)

    class StepsTokenizer:
        config_class = StepsConfig

    register_tokenizer(TokenizerSpec(name="steps-test", tokenizer_class=StepsTokenizer, defaults={"levels": 48}))
    try:
        assert "policy.tokenizer.levels = 48  rounding levels per value" in _help("train")
        assert "steps-test.levels = 48" in _help("compare")
        assert "policy.tokenizer.action_dim" not in _help("train")  # the shape comes from the data
    finally:
        del TOKENIZERS["steps-test"]
