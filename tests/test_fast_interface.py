"""Every input a FAST user passes to the processors and to ``beast tokenizer fit`` has a defined answer.

A result with the right number of rows, or one ``TypeError`` / ``ValueError`` whose message names
the argument: never another exception type, never a wrong row count. Driven by hypothesis.
"""

from __future__ import annotations

import json
import re
import warnings

import numpy as np
import pytest
import torch
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from beast.cli import app
from beast.data import smooth_chunks
from beast.processing import BeastProcessor, FastProcessor, token_rows
from beast.tokenizer import GripperDataWarning

T, D = 10, 3
DATA = smooth_chunks(64, T, D, seed=0)
BEAST = BeastProcessor.fit(DATA, num_basis=5)
FAST = FastProcessor.fit(DATA / np.abs(DATA).max(), vocab_size=300)
L = BEAST.num_tokens

ids = st.integers(-5, 400)
row = st.lists(ids, min_size=0, max_size=2 * L)
CONTAINERS = ["list", "tuple", "arrays", "tensors", "object", "2d-array", "2d-tensor", "bf16"]


def _batch(rows: list[list[int]], container: str):
    """The same rows as a FAST user may pass them; 2-D forms only when the rows have one length."""
    if container == "list":
        return [list(r) for r in rows]
    if container == "tuple":
        return tuple(tuple(r) for r in rows)
    if container == "arrays":
        return [np.array(r, dtype=np.int64) for r in rows]
    if container == "tensors":
        return [torch.tensor(r, dtype=torch.long) for r in rows]
    if container == "object":
        out = np.empty(len(rows), dtype=object)
        for i, r in enumerate(rows):
            out[i] = np.array(r, dtype=np.int64)
        return out
    width = len(rows[0]) if rows else L
    square = [list(r) + [0] * (width - len(r)) for r in rows] if rows else []
    square = [r[:width] for r in square]
    array = np.array(square, dtype=np.int64).reshape(len(rows), width)
    if container == "2d-array":
        return array
    tensor = torch.as_tensor(array)
    return tensor.to(torch.bfloat16) if container == "bf16" else tensor


def _named(exc: Exception, names: tuple[str, ...]) -> bool:
    return isinstance(exc, (TypeError, ValueError)) and any(f"`{n}`" in str(exc) for n in names)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(rows=st.lists(row, min_size=0, max_size=4), container=st.sampled_from(CONTAINERS), fast=st.booleans())
def test_decode_gives_one_row_per_input_row(rows, container, fast):
    batch = _batch(rows, container)
    processor = FAST if fast else BEAST
    actions, valid = processor.decode(batch, return_valid=True)
    assert actions.shape == (len(rows), T, D) and valid.shape == (len(rows),)
    if container in ("2d-array", "2d-tensor", "bf16"):  # the rows as passed: padded or cut to the first's length
        rows = [r.tolist() for r in np.asarray(batch.float() if hasattr(batch, "float") else batch)]
    if not fast:
        assert np.isfinite(actions).all()  # BEAST decodes every row
        for r, ok in zip(rows, valid, strict=True):
            assert ok == (len(r) == L and all(0 <= t < BEAST.vocab_size for t in r))


@settings(max_examples=100, deadline=None)
@given(one=row)
def test_one_flat_row_is_one_row(one):
    for batch in (one, np.array(one, dtype=np.int64), torch.tensor(one, dtype=torch.long)):
        if len(one) == 0 and isinstance(batch, list):
            continue  # an empty list is an empty batch; an empty (0,) array or tensor is one empty row
        assert BEAST.decode(batch).shape == (1, T, D)
    assert BEAST.decode([]).shape == (0, T, D) and FAST.decode([]).shape == (0, T, D)


WEIRD = st.one_of(
    st.none(), st.text(max_size=5), st.integers(), st.floats(allow_nan=True), st.booleans(),
    st.dictionaries(st.text(max_size=2), st.integers(), max_size=2),
    st.lists(st.one_of(st.integers(0, 9), st.lists(st.integers(0, 9), max_size=3), st.text(max_size=2)), max_size=4),
    st.builds(lambda n: np.zeros((1, 2, n)), st.integers(1, 3)),
    st.builds(lambda n: np.array(["a"] * n), st.integers(1, 3)),
)  # fmt: skip


@settings(max_examples=200, deadline=None)
@given(tokens=WEIRD, fast=st.booleans())
def test_any_other_token_input_is_a_result_or_one_error_naming_tokens(tokens, fast):
    processor = FAST if fast else BEAST
    try:
        expected = len(token_rows(tokens))
    except (TypeError, ValueError) as exc:
        assert _named(exc, ("tokens",)), exc
        with pytest.raises((TypeError, ValueError), match="`tokens`"):
            processor.decode(tokens)
        return
    assert processor.decode(tokens).shape == (expected, T, D)


ints = st.one_of(
    st.integers(-2, 60), st.builds(np.int64, st.integers(-2, 60)), st.builds(np.int32, st.integers(1, 60)),
    st.floats(-2, 60), st.booleans(), st.text(max_size=2), st.none(),
)  # fmt: skip


@settings(max_examples=200, deadline=None)
@given(time_horizon=ints, action_dim=ints)
def test_decode_options_take_numpy_ints_and_name_themselves(time_horizon, action_dim):
    tokens = BEAST(DATA[:2])
    try:
        out = BEAST.decode(tokens, time_horizon=time_horizon, action_dim=action_dim)
    except (TypeError, ValueError) as exc:
        assert _named(exc, ("time_horizon", "action_dim")), exc
        return
    assert out.shape[0] == 2 and out.shape[2] == D
    if time_horizon is not None:
        assert out.shape[1] == int(time_horizon)


shapes = st.lists(st.integers(0, 12), min_size=0, max_size=4).map(tuple)
dtypes = st.sampled_from([torch.float32, torch.float64, torch.bfloat16, torch.float16, "numpy", "list", "nan"])


@settings(max_examples=200, deadline=None)
@given(shape=shapes, dtype=dtypes)
def test_encoding_any_array_is_tokens_or_one_error_naming_action_chunk(shape, dtype):
    x = np.random.default_rng(0).normal(size=shape) * 0.1
    if dtype == "nan" and x.size:
        x.flat[0] = np.nan
    value = x if dtype in ("numpy", "nan") else x.tolist() if dtype == "list" else torch.tensor(x).to(dtype)
    for processor in (BEAST, FAST):
        try:
            out = processor(value)
        except (TypeError, ValueError) as exc:
            assert _named(exc, ("action_chunk",)), exc
            continue
        assert shape[-2:] == (T, D) and len(shape) in (2, 3) and dtype != "nan"
        assert len(out) == (1 if len(shape) == 2 else shape[0])


@settings(max_examples=80, deadline=None)
@given(shape=shapes, time_horizon=st.one_of(st.none(), st.integers(0, 15), st.builds(np.int64, st.integers(1, 15))))
def test_fit_on_any_array_is_a_processor_or_one_error_naming_its_argument(shape, time_horizon):
    x = np.random.default_rng(1).normal(size=shape)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            processor = BeastProcessor.fit(x, time_horizon=time_horizon, num_basis=5)
    except (TypeError, ValueError) as exc:
        assert _named(exc, ("action_data", "time_horizon", "action_dim", "num_basis", "seq_len")), exc
        return
    assert processor.action_dim == shape[-1]
    assert processor.time_horizon == (shape[1] if len(shape) == 3 else time_horizon)


def test_a_gripper_dof_that_is_not_two_valued_is_warned_with_its_values():
    with pytest.warns(GripperDataWarning, match=r"gripper DoF 2 has \d+ distinct values .* range"):
        BeastProcessor.fit(DATA, gripper_dims=(2,))
    binary = DATA.copy()
    binary[..., 2] = np.where(binary[..., 2] > 0, 1.0, -1.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error", GripperDataWarning)
        BeastProcessor.fit(binary, gripper_dims=(2,))


# ---------------------------------------------------------------- beast tokenizer fit
def _fit(tmp_path, array, *args):
    path = tmp_path / "data.npy"
    np.save(path, array)
    out = tmp_path / "tok"
    result = CliRunner().invoke(app, ["tokenizer", "fit", str(path), "--out", str(out), *args])
    return result, out


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(shape=st.lists(st.integers(0, 30), min_size=1, max_size=4).map(tuple),
       seq_len=st.one_of(st.none(), st.integers(-1, 40)), kind=st.sampled_from(["float", "int", "str"]))  # fmt: skip
def test_tokenizer_fit_never_tracebacks(tmp_path_factory, shape, seq_len, kind):
    tmp = tmp_path_factory.mktemp("fit")
    rng = np.random.default_rng(2)
    array = {"float": rng.normal(size=shape), "int": rng.integers(0, 3, size=shape),
             "str": np.full(shape, "a")}[kind]  # fmt: skip
    args = ["--num-basis", "5"] + ([] if seq_len is None else ["--seq-len", str(seq_len)])
    result, out = _fit(tmp, array, *args)
    if result.exit_code == 0:
        assert kind != "str" and (out / "processor_config.json").is_file()
        T_fit = json.loads((out / "fit_report.json").read_text())["seq_len"]
        assert T_fit == (shape[1] if len(shape) == 3 else seq_len)
        return
    assert result.exit_code == 2, result.output
    assert result.output.count("error:") == 1 and "Traceback" not in result.output
    assert not out.exists()  # nothing half-written


def test_tokenizer_fit_says_why(tmp_path):
    result, _ = _fit(tmp_path, np.zeros(100))
    assert result.exit_code == 2 and "data.npy: expected actions (B, T, D) or (S, D), got shape (100,)" in result.output
    result, _ = _fit(tmp_path, np.array([["a", "b"]]))
    assert result.exit_code == 2 and re.search(r"data\.npy: expected an array of numbers", result.output)
    result, _ = _fit(tmp_path, DATA, "--seq-len", "5")
    assert result.exit_code == 2 and "`--seq-len` 5 does not apply" in " ".join(result.output.split())
    result, _ = _fit(tmp_path, DATA, "--gripper-dim", "2", "--num-basis", "5")
    assert result.exit_code == 0 and "warning: gripper DoF 2 has" in " ".join(result.output.split())
