"""BEAST-D and its autoregressive / binning variants: decoding, losses, observations, language, config checks."""

import numpy as np
import pytest
import torch

from beast import BeastTokenizer
from beast.baselines import BinningTokenizer, FastTokenizer
from beast.data import ChunkDataset, Episode, load_demonstrations
from beast.policies import build_policy, fit_tokenizer, load_trained_policy
from beast.policies.beast_d import BeastDConfig, BeastDPolicy
from beast.policies.tokens import IGNORE
from beast.training import make_configs

CHUNK = 16
TINY = {"d_model": 32, "n_layer": 2, "n_head": 4, "chunk_size": CHUNK, "tokenizer.num_basis": 5, "dropout": 0.0}


def _make(demos_h5, obs="state", **extra):
    cameras = ("top",) if obs == "pixels" else ()
    ds = ChunkDataset(load_demonstrations(demos_h5, cameras=cameras), CHUNK, cameras=cameras)
    tiny = {k: v for k, v in TINY.items() if extra.get("tokenizer", "beast") == "beast" or "tokenizer." not in k}
    overrides = {f"policy.{k}": v for k, v in {**tiny, "obs": obs, **extra}.items()}
    cfg, _ = make_configs("beast-d", overrides=overrides)
    cfg = cfg.updated(env_state_dim=ds.env_state_dim, image_size=ds.image_size or cfg.image_size)
    torch.manual_seed(0)
    model = build_policy(cfg, fit_tokenizer(cfg, ds))
    model.set_normalization(ds.stats())
    return model, ds


def _batch(ds, n=5):
    return ds.batch(np.linspace(0, len(ds) - 1, n).astype(int))


@pytest.mark.parametrize(
    ("tokens", "decoding"), [("beast", "parallel"), ("beast", "autoregressive"), ("binning", "autoregressive")]
)
@pytest.mark.parametrize("obs", ["state", "pixels"])
def test_forward_backward_and_inference_shapes(tokens, decoding, obs, demos_h5):
    model, ds = _make(demos_h5, obs, tokenizer=tokens, decoding=decoding)
    L = (5 if tokens == "beast" else CHUNK) * 14
    assert model.config.num_action_tokens == L
    batch = ds.batch(np.arange(0, len(ds), 7))  # includes padded chunks at the episode ends
    loss, info = model(batch)
    assert torch.isfinite(loss) and {"ce", "accuracy", "l1"} <= set(info)
    assert loss.item() == pytest.approx(np.log(256), rel=0.1)  # near-uniform logits at initialisation
    loss.backward()
    grads = {n: p.grad for n, p in model.named_parameters()}
    assert all(g is not None for g in grads.values()), [n for n, g in grads.items() if g is None]
    model.eval()
    small = {k: v[:2] for k, v in batch.items()}
    assert model.logits(small, model.target_tokens(small)).shape == (2, L, 256)
    chunk = model.predict_action_chunk(small)
    assert chunk.shape == (2, CHUNK, 14) and chunk.dtype == torch.float32


def test_parallel_decoding_is_the_argmax_of_one_pass(demos_h5):
    model, ds = _make(demos_h5)
    model.eval()
    batch = _batch(ds)
    calls = []
    model.transformer.register_forward_hook(lambda *args: calls.append(1))
    tokens = model.predict_tokens(batch)
    assert len(calls) == 1
    assert torch.equal(tokens, model.logits(batch).argmax(-1))
    init = batch["qpos"] + 0.01
    chunk = model.predict_action_chunk(batch, init_action=init)
    assert torch.allclose(chunk, model.tokenizer.decode(tokens, init_action=init, dtype=torch.float32))


def test_parallel_decoding_attends_both_ways(demos_h5):
    """Every action token sees the whole sequence: changing the last query changes the first output."""
    model, ds = _make(demos_h5)
    model.eval()
    batch = _batch(ds, 2)
    obs = model._observation_tokens(batch)
    queries = model._structure().expand(2, -1, -1).clone()
    first = model.transformer(torch.cat([obs, queries], 1), causal=False)[:, obs.shape[1]]
    queries[:, -1] += torch.randn(queries.shape[-1])  # not a constant: LayerNorm would remove it
    changed = model.transformer(torch.cat([obs, queries], 1), causal=False)[:, obs.shape[1]]
    assert not torch.allclose(first, changed)


@pytest.mark.parametrize("tokens", ["beast", "binning"])
def test_autoregressive_kv_cache_equals_no_cache(tokens, demos_h5):
    model, ds = _make(demos_h5, tokenizer=tokens, decoding="autoregressive")
    # A trained-looking model: random logits would be near ties; sharpen them with a larger head.
    with torch.no_grad():
        model.head.weight.mul_(50)
    model.eval()
    batch = _batch(ds, 3)
    cached = model.predict_tokens(batch, use_cache=True)
    plain = model.predict_tokens(batch, use_cache=False)
    assert torch.equal(cached, plain)
    # Greedy decoding is consistent with teacher forcing on its own output.
    assert torch.equal(model.logits(batch, cached).argmax(-1), cached)


def test_autoregressive_training_is_causal(demos_h5):
    """The logits of token i do not depend on tokens >= i (teacher forcing leaks nothing)."""
    model, ds = _make(demos_h5, decoding="autoregressive")
    model.eval()
    batch = _batch(ds, 2)
    tokens = model.target_tokens(batch)
    changed = tokens.clone()
    changed[:, 20:] = (changed[:, 20:] + 7) % 256
    a, b = model.logits(batch, tokens), model.logits(batch, changed)
    assert torch.allclose(a[:, :21], b[:, :21], atol=1e-5) and not torch.allclose(a[:, 21:], b[:, 21:])


def test_fast_targets_end_with_eos_and_generation_stops_there(demos_h5):
    model, ds = _make(demos_h5, tokenizer="fast", decoding="autoregressive", **{"tokenizer.vocab_size": 300})
    assert isinstance(model.tokenizer, FastTokenizer) and model.tokenizer.config.vocab_size == 300
    assert model.eos == model.tokenizer.vocab_size and model.num_classes == model.eos + 1
    assert model.config.num_action_tokens == CHUNK * 14 + 1
    batch = _batch(ds, 4)
    targets = model.target_tokens(batch)
    for row, tokens in zip(targets, model.tokenizer.encode(batch["action"]), strict=True):
        n = len(tokens)
        assert torch.equal(row[:n], tokens) and row[n] == model.eos and (row[n + 1 :] == IGNORE).all()
    loss, info = model(batch)
    assert torch.isfinite(loss) and 0.0 <= info["decodable"] <= 1.0
    loss.backward()
    assert model.token_embed.weight.grad.abs().sum() > 0 and model.position_embed.weight.grad.abs().sum() > 0
    # Sharpened random logits (greedy choices far from ties); -1 after each sequence's eos.
    with torch.no_grad():
        model.head.weight.mul_(50)
    model.eval()
    free = model.predict_tokens(batch)
    assert torch.equal(free, model.predict_tokens(batch, use_cache=False))
    inputs = free.masked_fill(free < 0, model.eos)
    assert torch.equal(model._cut_at_eos(model.logits(batch, inputs).argmax(-1)), free)


def test_fast_chunks_that_do_not_decode_are_reported_invalid(demos_h5):
    model, ds = _make(demos_h5, tokenizer="fast", decoding="autoregressive")
    batch = _batch(ds, 2)
    good = torch.nn.utils.rnn.pad_sequence(model.tokenizer.encode(batch["action"]), batch_first=True, padding_value=-1)
    bad = good.clone()
    bad[1, 1:] = -1  # one token: far fewer than T·D coefficients
    init = batch["prev_action"]
    chunk, valid = model.decode_tokens(bad, init)
    assert valid.tolist() == [True, False]
    assert torch.isnan(chunk[1]).all()  # never a made-up action
    assert torch.allclose(chunk[0], model.decode_tokens(good, init)[0][0])
    assert model.decode_tokens(good, None)[1].all()

    # The executor holds the last executed action instead of a chunk that did not decode.
    from beast.policies import ChunkExecutor

    model.predict_tokens = lambda b: bad[1:]
    ex = ChunkExecutor(model)
    obs = {"qpos": batch["qpos"][0].numpy(), "env_state": batch["env_state"][0].numpy()}
    out = ex.predict_chunk(obs)
    assert ex.invalid_chunks == 1
    assert np.allclose(out, obs["qpos"][None].repeat(CHUNK, 0))


def _two_task_dataset(demos_h5):
    episodes = load_demonstrations(demos_h5)
    for i, ep in enumerate(episodes):
        ep.task = ("pick the cube", "open the drawer")[i % 2]
    return ChunkDataset(episodes, CHUNK)


def test_language_per_sample_from_the_batch_tasks(demos_h5):
    ds = _two_task_dataset(demos_h5)
    assert ds.tasks == ("open the drawer", "pick the cube")
    cfg, _ = make_configs("beast-d", overrides={f"policy.{k}": v for k, v in TINY.items()})
    cfg = cfg.updated(env_state_dim=ds.env_state_dim, tasks=ds.tasks)
    model = build_policy(cfg, fit_tokenizer(cfg, ds)).eval()
    model.set_normalization(ds.stats())
    first, second = ds.batch(np.array([0])), ds.batch(np.array([40]))
    assert first["task"] == ["pick the cube"] and second["task"] == ["open the drawer"]
    same_obs = {**first, "task": ["open the drawer"]}
    assert not torch.allclose(model.logits(first), model.logits(same_obs))
    mixed = ds.batch(np.array([0, 40]))
    assert torch.allclose(model.logits(mixed), torch.cat([model.logits(first), model.logits(second)]), atol=1e-5)
    with pytest.raises(ValueError, match="expected one of the 2"):
        model.logits({**first, "task": ["fold the towel"]})
    with pytest.raises(ValueError, match="instruction ''"):  # two tasks, no task in the batch, no default
        model.logits({k: v for k, v in first.items() if k != "task"})
    with pytest.raises(ValueError, match="list of 1 strings"):
        model.logits({**first, "task": "pick the cube"})


def test_first_point_free_when_actions_are_not_joint_positions(demos_h5):
    episodes = [Episode(ep.action[:, :7], ep.qpos, ep.env_state) for ep in load_demonstrations(demos_h5)]
    ds = ChunkDataset(episodes, CHUNK)
    batch = ds.batch(np.array([0, 5]))
    assert torch.equal(batch["prev_action"][0], batch["action"][0, 0])  # t = 0: the first action
    cfg, _ = make_configs("beast-d", overrides={f"policy.{k}": v for k, v in TINY.items()})
    cfg = cfg.updated(env_state_dim=ds.env_state_dim, action_dim=7, fix_first_point=False)
    model = build_policy(cfg, fit_tokenizer(cfg, ds)).eval()
    model.set_normalization(ds.stats())
    assert torch.equal(model.target_tokens(batch), model.tokenizer.encode(batch["action"]))
    assert model.predict_action_chunk(batch).shape == (2, CHUNK, 7)  # no init_action: qpos has 14 values


@pytest.mark.parametrize(("tokens", "decoding"), [("beast", "parallel"), ("fast", "autoregressive")])
def test_learns_a_small_batch(tokens, decoding, demos_h5):
    model, ds = _make(demos_h5, tokenizer=tokens, decoding=decoding)
    batch = _batch(ds, 8)
    opt = torch.optim.AdamW(model.parameters(), lr=3e-3)
    first = None
    for _ in range(60):
        loss, info = model(batch)
        first = first if first is not None else info
        opt.zero_grad()
        loss.backward()
        opt.step()
    assert info["ce"] < 0.6 * first["ce"] and info["accuracy"] > 0.2
    if tokens == "fast":  # teacher-forced sequences now end where they should and decode
        assert info["decodable"] > first["decodable"] and info["decodable"] >= 0.5
    else:
        assert info["l1"] < first["l1"]


def test_targets_fix_the_first_control_point_to_the_previous_action(demos_h5):
    model, ds = _make(demos_h5)
    batch = _batch(ds)
    expected = model.tokenizer.encode(batch["action"], init_action=batch["prev_action"])
    assert torch.equal(model.target_tokens(batch), expected)
    binning, ds = _make(demos_h5, tokenizer="binning")
    assert isinstance(binning.tokenizer, BinningTokenizer)
    assert torch.equal(binning.target_tokens(batch), binning.tokenizer.encode(batch["action"]))


def test_film_conditions_the_image_features_on_language(demos_h5):
    model, ds = _make(demos_h5, "pixels")
    batch = _batch(ds, 2)
    loss, _ = model(batch)
    loss.backward()
    film = model.backbone[0].film
    assert all(lin.weight.grad is not None and lin.weight.grad.abs().sum() > 0 for lin in film)
    assert model.task_embedding.grad.abs().sum() > 0


def test_needs_a_matching_fitted_tokenizer():
    cfg = BeastDConfig(
        env_state_dim=7, chunk_size=CHUNK, tokenizer={"name": "beast", "num_basis": 5}, d_model=32, n_head=4
    )
    with pytest.raises(ValueError, match="tokenizer"):
        BeastDPolicy(cfg, None)
    with pytest.raises(ValueError, match="BeastTokenizer"):
        BeastDPolicy(cfg, BinningTokenizer(14, CHUNK).fit(np.zeros((40, 14))))
    with pytest.raises(ValueError, match="num_basis=5"):
        BeastDPolicy(cfg, BeastTokenizer(14, CHUNK, 6).fit(np.random.default_rng(0).normal(size=(40, 14))))
    with pytest.raises(ValueError, match="fitted"):
        BeastDPolicy(cfg, BeastTokenizer(14, CHUNK, 5))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(tokenizer="fast"), "tokenizer='fast'"),
        (dict(decoding="beam"), "decoding"),
        (dict(language="t5"), "language"),
        (dict(language="clip"), "instruction"),
        (dict(d_model=30, n_head=4), "n_head"),
        (dict(chunk_size=10, tokenizer={"name": "beast", "num_basis": 20}), "tokenizer.num_basis"),
        (dict(dropout=1.0), "dropout"),
        (dict(backbone_norm="layer"), "backbone_norm"),
    ],
)
def test_config_errors(kwargs, match):
    with pytest.raises(ValueError, match=match):
        BeastDConfig(**kwargs)


def test_config_round_trip_and_presets():
    cfg = BeastDConfig(decoding="autoregressive", tokenizer="binning", cameras=("top", "angle"))
    assert BeastDConfig.from_dict(cfg.to_dict()) == cfg
    paper, train = make_configs("beast-d")
    assert (paper.d_model, paper.n_layer, paper.n_head, paper.dropout) == (256, 6, 8, 0.1)
    assert (train.lr, train.betas, train.weight_decay) == (3e-4, (0.9, 0.999), 0.05)
    cpu, _ = make_configs("beast-d", preset="cpu", overrides={"decoding": "autoregressive"})
    assert cpu.d_model == 128 and cpu.decoding == "autoregressive"


def test_trains_resumes_and_runs_as_a_controller(demos_h5, tmp_path):
    from beast.training import train

    overrides = {f"policy.{k}": v for k, v in TINY.items()}
    overrides.update({"train.steps": 4, "train.save_every": 2, "train.batch_size": 4, "train.log_every": 1,
                      "policy.dropout": 0.1, "policy.decoding": "autoregressive"})  # fmt: skip
    pcfg, tcfg = make_configs("beast-d", overrides=overrides)
    straight, stopped = tmp_path / "straight", tmp_path / "stopped"
    train("beast-d", demos_h5, straight, policy_config=pcfg, train_config=tcfg, progress=False)
    train("beast-d", demos_h5, stopped, policy_config=pcfg, train_config=tcfg, steps=2, progress=False)
    train("beast-d", demos_h5, stopped, resume=True, steps=4, progress=False)
    losses = [[row.split(",")[2] for row in (p / "metrics.csv").read_text().splitlines()] for p in (straight, stopped)]
    assert losses[0] == losses[1] and len(losses[0]) == 5  # header + 4 steps; column 2 is ce
    a, b = (load_trained_policy(p) for p in (straight, stopped))
    for (name, p), q in zip(a.model.state_dict().items(), b.model.state_dict().values(), strict=True):
        assert torch.equal(p, q), name
    assert isinstance(a.model.tokenizer, BeastTokenizer) and a.model.config.decoding == "autoregressive"
    ep = load_demonstrations(demos_h5)[0]
    obs = {"qpos": ep.qpos[0], "env_state": ep.env_state[0]}
    first = a.predict_chunk(obs)
    assert first.shape == (CHUNK, 14)
    np.testing.assert_allclose(a.model.tokenizer.decode(a.model.predict_tokens(a._batch(obs)).numpy(),
                                                        init_action=ep.qpos[0])[0], first, atol=1e-5)  # fmt: skip


# ---------------------------------------------------------------- language encoders (tiny, random, offline)
def _tiny_text_model(kind, folder):
    from tokenizers import Tokenizer, models, pre_tokenizers, processors
    from transformers import BertConfig, BertModel, CLIPTextConfig, CLIPTextModelWithProjection, PreTrainedTokenizerFast

    words = ["[PAD]", "[UNK]", "[EOS]", "pick", "the", "cube", "insert", "peg", "socket", "and", "up"]
    raw = Tokenizer(models.WordLevel({w: i for i, w in enumerate(words)}, unk_token="[UNK]"))
    raw.pre_tokenizer = pre_tokenizers.Whitespace()
    raw.post_processor = processors.TemplateProcessing(single="$A [EOS]", special_tokens=[("[EOS]", 2)])
    tok = PreTrainedTokenizerFast(tokenizer_object=raw, pad_token="[PAD]", unk_token="[UNK]", eos_token="[EOS]")
    tok.save_pretrained(folder)
    torch.manual_seed(0)
    if kind == "clip":
        cfg = CLIPTextConfig(vocab_size=len(words), hidden_size=32, intermediate_size=64, num_hidden_layers=2,
                             num_attention_heads=4, max_position_embeddings=16, projection_dim=24,
                             bos_token_id=2, eos_token_id=2, pad_token_id=0)  # fmt: skip
        CLIPTextModelWithProjection(cfg).save_pretrained(folder)
    else:
        cfg = BertConfig(vocab_size=len(words), hidden_size=32, intermediate_size=64, num_hidden_layers=2,
                         num_attention_heads=4, max_position_embeddings=16)  # fmt: skip
        BertModel(cfg).save_pretrained(folder)
    return str(folder)


@pytest.mark.parametrize(("kind", "dim"), [("clip", 24), ("sentence", 32)])
def test_text_encoders_and_language_conditioned_policy(kind, dim, demos_h5, tmp_path):
    pytest.importorskip("transformers")
    from beast.models.text import TextEncoder

    folder = _tiny_text_model(kind, tmp_path / kind)
    enc = TextEncoder(kind, folder)
    emb = enc(["pick the cube", "insert the peg and the socket"])
    assert emb.shape == (2, dim) == (2, enc.dim) and emb.dtype == torch.float32
    assert not torch.allclose(emb[0], emb[1])
    if kind == "sentence":
        assert torch.allclose(emb.norm(dim=-1), torch.ones(2))
    with pytest.raises(TypeError, match="texts"):
        enc("pick the cube")
    model, ds = _make(demos_h5, language=kind, language_model=folder, instruction="pick the cube")
    assert torch.allclose(model.instruction_embedding, emb[0])
    assert "instruction_embedding" in model.state_dict()
    loss, _ = model(_batch(ds, 2))
    loss.backward()
    assert model.language_proj.weight.grad.abs().sum() > 0


@pytest.mark.parametrize("tokens", ["beast", "binning"])
def test_regression_head_on_the_same_network(tokens, demos_h5):
    """decoding="regression": the parallel network with one real value per query (the study's continuous arms)."""
    model, ds = _make(demos_h5, tokenizer=tokens, decoding="regression")
    tokens_model, _ = _make(demos_h5, tokenizer=tokens)
    n = lambda m: sum(p.numel() for p in m.parameters())  # noqa: E731
    assert (
        model.head.out_features == 1 and n(tokens_model) - n(model) == 33 * 255
    )  # only the head differs (weights and biases)
    batch = _batch(ds, 9)
    loss, info = model(batch)
    loss.backward()
    assert torch.isfinite(loss) and {"l1", "l1_actions"} <= set(info)
    assert all(p.grad is not None and p.grad.abs().sum() > 0 for p in model.head.parameters())
    model.eval()
    chunk = model.predict_action_chunk(batch)
    assert chunk.shape == (9, CHUNK, 14) and chunk.dtype == torch.float32 and torch.isfinite(chunk).all()
    # training on one batch fits it: the loss goes down
    opt = torch.optim.Adam(model.parameters(), lr=3e-3)
    model.train()
    first = float(model(batch)[0])
    for _ in range(80):
        opt.zero_grad()
        model(batch)[0].backward()
        opt.step()
    assert float(model(batch)[0]) < 0.85 * first
    if tokens == "beast":  # the first control point sits at the last executed action
        init = batch["prev_action"]
        assert torch.allclose(model.eval().predict_action_chunk(batch, init_action=init)[:, 0], init, atol=0.2)


def test_regression_learns_declared_grippers_and_refuses_fast(demos_h5):
    model, ds = _make(demos_h5, decoding="regression", **{"tokenizer.gripper_dims": [6, 13]})
    loss, info = model(_batch(ds, 9))
    loss.backward()
    assert info["l1_gripper_points"] > 0
    with pytest.raises(ValueError, match="`decoding` expected 'autoregressive' with tokenizer='fast'"):
        make_configs("beast-d", overrides={"policy.tokenizer": "fast", "policy.decoding": "regression"})
