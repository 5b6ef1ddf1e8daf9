"""BEAST-F on a tiny random Florence-2: parallel (bidirectional) and autoregressive decoding, ids, persistence."""

import numpy as np
import pytest
import torch

pytest.importorskip("transformers")

from beast.data import ChunkDataset, load_demonstrations
from beast.policies import build_policy, fit_tokenizer, load_trained_policy
from beast.policies.beast_f import BeastFConfig
from beast.training import make_configs

CHUNK = 16
TINY = {
    "vlm": "tiny",
    "vlm_image_size": [64, 64],
    "chunk_size": CHUNK,
    "tokenizer.num_basis": 5,
    "instruction": "pick the cube",
    "max_prompt_tokens": 192,
}


def _overrides(**extra):
    tiny = {k: v for k, v in TINY.items() if extra.get("tokenizer", "beast") == "beast" or "tokenizer." not in k}
    return {f"policy.{k}": v for k, v in {**tiny, **extra}.items()}


@pytest.fixture(scope="module")
def data(demos_h5):
    return ChunkDataset(load_demonstrations(demos_h5, cameras=("top",)), CHUNK, cameras=("top",))


def _make(ds, **extra):
    cfg, _ = make_configs("beast-f", overrides=_overrides(**extra))
    cfg = cfg.updated(image_size=ds.image_size)
    model = build_policy(cfg, fit_tokenizer(cfg, ds))
    model.set_normalization(ds.stats())
    return model


def _batch(ds, n=3):
    return ds.batch(np.linspace(0, len(ds) - 1, n).astype(int))


@pytest.mark.parametrize(
    ("tokens", "decoding"), [("beast", "parallel"), ("beast", "autoregressive"), ("binning", "parallel")]
)
def test_forward_backward_and_inference(tokens, decoding, data):
    model = _make(data, tokenizer=tokens, decoding=decoding)
    batch = _batch(data, 4)
    loss, info = model(batch)
    assert torch.isfinite(loss) and {"ce", "accuracy", "l1"} <= set(info)
    loss.backward()
    assert model.vlm.model.vision_tower.convs[0].conv.weight.grad.abs().sum() > 0  # DaViT is fine-tuned
    assert model.proprio.weight.grad.abs().sum() > 0
    model.eval()
    chunk = model.predict_action_chunk({k: v[:2] for k, v in batch.items()})
    assert chunk.shape == (2, CHUNK, 14) and chunk.dtype == torch.float32


def test_parallel_decoding_is_one_pass_and_bidirectional(data):
    model = _make(data).eval()
    batch = _batch(data, 2)
    calls = []
    model.vlm.model.language_model.decoder.register_forward_hook(lambda *args: calls.append(1))
    tokens = model.predict_tokens(batch)
    assert len(calls) == 1 and torch.equal(tokens, model.logits(batch).argmax(-1))
    before = model.logits(batch)
    with torch.no_grad():
        model.action_queries[-1] += torch.randn(model.action_queries.shape[-1])
    after = model.logits(batch)
    # a later decoder input changes the first output: the decoder self-attention is bidirectional
    assert not torch.allclose(before[:, 0], after[:, 0], atol=1e-6)


def test_autoregressive_cache_equals_no_cache_and_is_causal(data):
    model = _make(data, decoding="autoregressive")
    with torch.no_grad():  # sharpen the random logits: greedy choices are then far from ties
        model.vlm.lm_head.weight.mul_(20)
    model.eval()
    batch = _batch(data, 2)
    cached = model.predict_tokens(batch, use_cache=True)
    assert torch.equal(cached, model.predict_tokens(batch, use_cache=False))
    assert torch.equal(model.logits(batch, cached).argmax(-1), cached)
    changed = cached.clone()
    changed[:, 30:] = (changed[:, 30:] + 9) % 256
    a, b = model.logits(batch, cached), model.logits(batch, changed)
    assert torch.allclose(a[:, :31], b[:, :31], atol=1e-5) and not torch.allclose(a[:, 31:], b[:, 31:])


def test_fast_head_on_the_florence_decoder(data):
    model = _make(data, tokenizer="fast", decoding="autoregressive", **{"tokenizer.vocab_size": 400})
    loc0 = model.action_id_offset
    eos_id = model.vlm.model.language_model.config.eos_token_id
    assert model.class_ids.tolist() == [*range(loc0, loc0 + model.tokenizer.vocab_size), eos_id]
    batch = _batch(data, 3)
    loss, info = model(batch)
    assert torch.isfinite(loss) and "decodable" in info
    loss.backward()
    with torch.no_grad():
        model.vlm.lm_head.weight.mul_(20)
    model.eval()
    free = model.predict_tokens(batch)
    assert torch.equal(free, model.predict_tokens(batch, use_cache=False))
    inputs = free.masked_fill(free < 0, model.eos)
    assert torch.equal(model._cut_at_eos(model.logits(batch, inputs).argmax(-1)), free)
    assert model.predict_action_chunk(batch).shape == (3, CHUNK, 14)
    with pytest.raises(TypeError, match="FAST"):
        model.to_vlm_ids(free)


def test_prompts_per_sample_are_padded_and_masked(data):
    model = _make(data).eval()
    rows = np.linspace(0, len(data) - 1, 2).astype(int)
    tasks = ["pick the cube", "open the top drawer and put the bowl inside"]
    mixed = {**data.batch(rows), "task": tasks}
    ids, mask = model._prompts(mixed, 2)
    assert mask is not None and mask[0].sum() < mask[1].sum() == ids.shape[1]
    alone = [model.logits({**data.batch(rows[i : i + 1]), "task": [t]}) for i, t in enumerate(tasks)]
    assert torch.allclose(model.logits(mixed), torch.cat(alone), atol=1e-5)  # padding changes nothing
    assert not torch.allclose(alone[0], model.logits({**data.batch(rows[:1]), "task": tasks[1:]}))
    default = model.logits(data.batch(rows[:1]))  # no task in the batch: config.instruction
    assert torch.allclose(default, alone[0], atol=1e-6)


def test_action_ids_are_the_location_tokens(data):
    model = _make(data)
    from beast.models.florence import random_florence

    _, text_tokenizer = random_florence("tiny")
    loc0 = text_tokenizer.convert_tokens_to_ids("<loc_0>")
    assert model.action_id_offset == loc0 and model.class_ids[-1] == loc0 + 255
    tokens = torch.tensor([[0, 255, 17] + [3] * 67])
    ids = model.to_vlm_ids(tokens)
    assert ids[0, :3].tolist() == [loc0, loc0 + 255, loc0 + 17]
    assert torch.equal(model.from_vlm_ids(ids), tokens)
    with pytest.raises(ValueError, match="action ids"):
        model.from_vlm_ids(ids - 1)
    # the restricted logits are the language-model head's logits at the action ids
    model.eval()
    batch = _batch(data, 1)
    memory, _ = model.encode(batch)
    L = model.config.num_action_tokens
    hidden = model.vlm.model.language_model.decoder(
        inputs_embeds=model.action_queries[None],
        encoder_hidden_states=memory,
        attention_mask=memory.new_zeros(1, 1, L, L),
    ).last_hidden_state
    full = model.vlm.lm_head(hidden)
    assert torch.allclose(model.logits(batch), full[..., model.class_ids], atol=1e-5)


def test_encoder_input_layout(data):
    with_proprio, without = _make(data), _make(data, use_proprio=False)
    batch = _batch(data, 1)
    n_image = (64 // 32) * (64 // 32) + 1
    n_prompt = with_proprio._prompts(batch, 1)[0].shape[1]
    assert with_proprio.encode(batch)[0].shape[1] == n_image + 1 + n_prompt
    assert without.encode(batch)[0].shape[1] == n_image + n_prompt and not hasattr(without, "proprio")
    assert with_proprio.config.prompt("pick the cube").endswith("Task Instruction: pick the cube")


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(obs="state"), "pixels"),
        (dict(vlm_image_size=(16, 64)), "vlm_image_size"),
        (dict(decoding="beam"), "decoding"),
        (dict(chunk_size=10, tokenizer={"name": "beast", "num_basis": 20}), "tokenizer.num_basis"),
    ],
)
def test_config_errors(kwargs, match):
    with pytest.raises(ValueError, match=match):
        BeastFConfig(**kwargs)


def test_bad_vlm_and_id_offset(data):
    with pytest.raises(ValueError, match="action_id_offset"):
        _make(data, action_id_offset=1100)  # the tiny vocabulary has 1261 ids
    with pytest.raises(ValueError, match="vlm"):
        _make(data, vlm=str(data.episodes[0].action.shape) + "/no/such/folder")
    paper, train = make_configs("beast-f", preset="paper")
    assert (paper.chunk_size, paper.num_basis, train.lr, train.betas, train.ema_decay) == (
        20,
        10,
        2e-5,
        (0.9, 0.95),
        0.999,
    )
    assert train.hold_steps == 7000 and paper.vlm == "florence-community/Florence-2-base"


def test_trains_resumes_saves_and_runs_as_a_controller(demos_h5, tmp_path):
    from beast.training import train

    overrides = _overrides()
    overrides.update({"train.steps": 4, "train.save_every": 2, "train.batch_size": 2, "train.log_every": 1,
                      "train.ema_decay": 0.9, "policy.cameras": ["top"]})  # fmt: skip
    pcfg, tcfg = make_configs("beast-f", preset="cpu", overrides=overrides)
    straight, stopped = tmp_path / "straight", tmp_path / "stopped"
    train("beast-f", demos_h5, straight, policy_config=pcfg, train_config=tcfg, progress=False)
    train("beast-f", demos_h5, stopped, policy_config=pcfg, train_config=tcfg, steps=2, progress=False)
    train("beast-f", demos_h5, stopped, resume=True, steps=4, progress=False)
    losses = [[row.split(",")[2] for row in (p / "metrics.csv").read_text().splitlines()] for p in (straight, stopped)]
    assert losses[0] == losses[1] and len(losses[0]) == 5
    a, b = (load_trained_policy(p) for p in (straight, stopped))
    for (name, p), q in zip(a.model.state_dict().items(), b.model.state_dict().values(), strict=True):
        assert torch.equal(p, q), name
    ep = load_demonstrations(demos_h5, cameras=("top",))[0]
    obs = {"qpos": ep.qpos[0], "images": {"top": ep.images["top"][0]}}
    chunk = a.predict_chunk(obs)
    assert chunk.shape == (CHUNK, 14) and np.allclose(chunk[0], b.predict_chunk(obs)[0])
