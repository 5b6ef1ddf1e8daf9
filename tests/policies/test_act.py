"""ACT and BEAST-ACT networks: shapes, the CVAE path, losses, inference and config checks."""

import numpy as np
import pytest
import torch

from beast import BeastTokenizer
from beast.data import ChunkDataset, load_demonstrations
from beast.policies import build_policy, fit_tokenizer
from beast.policies.act import ACTConfig, ACTPolicy, BeastACTConfig
from beast.training import make_configs

TINY = dict(
    hidden_dim=32, n_heads=4, dim_feedforward=64, n_encoder_layers=1, n_decoder_layers=2, n_vae_encoder_layers=1
)
CHUNK = 16


def _make(policy: str, demos_h5, obs: str = "state", **extra):
    cameras = ("top",) if obs == "pixels" else ()
    ds = ChunkDataset(load_demonstrations(demos_h5, cameras=cameras), CHUNK, cameras=cameras)
    overrides = {f"policy.{k}": v for k, v in {**TINY, **extra}.items()}
    cfg, _ = make_configs(policy, overrides={"policy.chunk_size": CHUNK, "policy.obs": obs, **overrides})
    cfg = cfg.updated(env_state_dim=ds.env_state_dim, image_size=ds.image_size or cfg.image_size)
    tok = fit_tokenizer(cfg, ds.all_actions())
    model = build_policy(cfg, tok)
    model.set_normalization(ds.stats())
    return model, ds


@pytest.mark.parametrize("policy", ["act", "beast-act"])
def test_env_projection_linear_is_one_projection_of_the_object_pose(policy, demos_h5):
    extra = {"num_basis": 6} if policy == "beast-act" else {}
    model, ds = _make(policy, demos_h5, env_projection="linear", **extra)
    assert isinstance(model.env_proj, torch.nn.Linear) and model.env_proj.in_features == ds.env_state_dim
    default, _ = _make(policy, demos_h5, **extra)
    assert isinstance(default.env_proj, torch.nn.Sequential)  # ours: linear, ReLU, linear
    loss, _ = model(ds.batch(np.arange(0, len(ds), 7)))
    loss.backward()
    assert model.env_proj.weight.grad.abs().sum() > 0


@pytest.mark.parametrize("policy", ["act", "beast-act"])
@pytest.mark.parametrize("obs", ["state", "pixels"])
def test_forward_backward_shapes(policy, obs, demos_h5):
    extra = {"num_basis": 6} if policy == "beast-act" else {}
    model, ds = _make(policy, demos_h5, obs, **extra)
    batch = ds.batch(np.arange(0, len(ds), 7))  # includes padded chunks at the episode ends
    assert batch["action_is_pad"].any()
    loss, info = model(batch)
    assert loss.ndim == 0 and torch.isfinite(loss) and {"l1", "kl"} <= set(info)
    loss.backward()
    grads = [p.grad for p in model.parameters() if p.requires_grad]
    assert all(g is not None for g in grads) and sum(float(g.abs().sum()) for g in grads) > 0
    chunk = model.eval().predict_action_chunk({k: v[:3] for k, v in batch.items()})
    assert chunk.shape == (3, CHUNK, 14) and chunk.dtype == torch.float32


def test_decoder_queries_are_the_beast_control_points(demos_h5):
    act, _ = _make("act", demos_h5)
    beast_act, _ = _make("beast-act", demos_h5, num_basis=6)
    assert act.queries.weight.shape[0] == CHUNK and beast_act.queries.weight.shape[0] == 6


def test_cvae_posterior_and_prior(demos_h5):
    model, ds = _make("act", demos_h5)
    batch = ds.batch(np.arange(8))
    torch.manual_seed(0)
    _, info = model(batch)
    assert info["kl"] > 0
    # The posterior depends on the demonstrated actions; at inference the latent is zero.
    mu1, _ = model._posterior(batch["qpos"], model.action_norm(batch["action"]), batch["action_is_pad"])
    mu2, _ = model._posterior(batch["qpos"], model.action_norm(batch["action"] + 0.3), batch["action_is_pad"])
    assert not torch.allclose(mu1, mu2)
    model.eval()
    assert torch.equal(model.predict_action_chunk(batch), model.predict_action_chunk(batch))
    no_vae, _ = _make("act", demos_h5, use_vae=False)
    assert model(batch)[1]["kl"] > 0 and no_vae(batch)[1]["kl"] == 0


def test_act_loss_ignores_padded_steps(demos_h5):
    model, ds = _make("act", demos_h5, use_vae=False)
    model.eval()
    batch = ds.batch(np.array([len(ds) - 3]))  # the last steps of an episode: mostly padding
    assert batch["action_is_pad"].sum() == CHUNK - 3
    changed = {**batch, "action": batch["action"].clone()}
    changed["action"][:, 3:] += 5.0
    assert model(batch)[1]["l1"] == pytest.approx(model(changed)[1]["l1"])


@pytest.mark.parametrize("loss", ["actions", "control_points", "both"])
def test_beast_act_losses(loss, demos_h5):
    model, ds = _make("beast-act", demos_h5, num_basis=6, beast_loss=loss)
    _, info = model(ds.batch(np.arange(8)))
    assert "l1_actions" in info  # reported whatever the loss, for comparisons
    if loss == "both":
        assert info["l1"] == pytest.approx(info["l1_actions"] + info["l1_control_points"], rel=1e-5)
    elif loss == "actions":
        assert info["l1"] == pytest.approx(info["l1_actions"])
    else:
        assert info["l1"] == pytest.approx(info["l1_control_points"])


def _manual_action_l1(model, batch, scale, weight):
    """The decoded-action L1 computed by hand: |decoded - action| / scale, weighted mean over real steps."""
    ctrl = model._decode(batch, torch.zeros(batch["qpos"].shape[0], model.config.latent_dim))
    decoded = model.tokenizer.decode_continuous(ctrl, init_action=batch["prev_action"])
    w = (~batch["action_is_pad"]).float()[..., None] * weight[:, None]
    return float(((decoded - batch["action"]).abs() / scale * w).sum().detach() / (w.sum() * decoded.shape[-1]))


@pytest.mark.parametrize(("units", "tail"), [("tokenizer", 1.0), ("std", 1.0), ("tokenizer", 3.0), ("std", 0.5)])
def test_beast_act_loss_units_and_tail_weight(units, tail, demos_h5):
    model, ds = _make("beast-act", demos_h5, num_basis=6, use_vae=False, beast_loss_units=units, tail_weight=tail)
    model.eval()
    batch = ds.batch(np.arange(0, len(ds), 5))
    scale = model.action_norm.std if units == "std" else model.tokenizer.normalizer.scale_like(batch["action"])
    weight = torch.linspace(1.0, tail, CHUNK)
    assert model(batch)[1]["l1_actions"] == pytest.approx(_manual_action_l1(model, batch, scale, weight), rel=1e-5)


def test_beast_act_control_point_loss_in_std_units(demos_h5):
    """In std units the control-point error of each DoF is scaled by half range / std."""
    kw = dict(num_basis=6, use_vae=False, beast_loss="control_points")
    by_range, ds = _make("beast-act", demos_h5, **kw)
    by_std, _ = _make("beast-act", demos_h5, **kw, beast_loss_units="std")
    by_std.load_state_dict(by_range.state_dict())
    by_range.eval(), by_std.eval()
    batch = ds.batch(np.arange(0, len(ds), 5))
    pred = by_range._decode(batch, torch.zeros(batch["qpos"].shape[0], by_range.config.latent_dim))
    target, _ = by_range._targets(batch)
    factor = by_range.tokenizer.normalizer.scale_like(pred) / by_range.action_norm.std
    weight = torch.ones_like(pred)
    weight[:, 0] = 0.0
    expected = float(((pred - target).abs() * factor * weight).sum() / weight.sum())
    assert by_std(batch)[1]["l1_control_points"] == pytest.approx(expected, rel=1e-5)


def test_beast_act_chunk_starts_at_init_action(demos_h5):
    model, ds = _make("beast-act", demos_h5, num_basis=6)
    model.eval()
    batch = ds.batch(np.arange(4))
    init = batch["prev_action"] + 0.05
    z = torch.zeros(4, model.config.latent_dim)
    ctrl = model._decode(batch, z)
    at_zero = model.tokenizer.decode_continuous(ctrl, init_action=init, times=[0.0])[:, 0]
    torch.testing.assert_close(at_zero, init)
    chunk = model.predict_action_chunk(batch, init_action=init)
    torch.testing.assert_close(chunk, model.tokenizer.decode_continuous(ctrl, init_action=init))


def test_beast_act_needs_a_matching_tokenizer():
    cfg = BeastACTConfig(env_state_dim=7, chunk_size=CHUNK, tokenizer={"name": "beast", "num_basis": 6}, **TINY)
    with pytest.raises(ValueError, match="tokenizer"):
        ACTPolicy(cfg)
    wrong = BeastTokenizer(action_dim=14, seq_len=CHUNK, num_basis=7)
    with pytest.raises(ValueError, match="num_basis"):
        ACTPolicy(cfg, wrong)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(obs="video"), "obs"),
        (dict(hidden_dim=30, n_heads=4), "n_heads"),
        (dict(replan_every=0), "replan_every"),
        (dict(dropout=1.0), "dropout"),
        (dict(obs="pixels", cameras=()), "cameras"),
        (dict(tasks=("a", "a")), "tasks"),
        (dict(env_projection="mlp2"), "env_projection"),
    ],
)
def test_config_errors(kwargs, match):
    with pytest.raises(ValueError, match=match):
        ACTConfig(**kwargs)


def test_beast_config_errors_and_round_trip():
    with pytest.raises(ValueError, match="num_basis"):
        BeastACTConfig(chunk_size=10, tokenizer={"name": "beast", "num_basis": 20})
    with pytest.raises(ValueError, match="beast_loss"):
        BeastACTConfig(beast_loss="mse")
    with pytest.raises(ValueError, match="beast_loss_units"):
        BeastACTConfig(beast_loss_units="range")
    with pytest.raises(ValueError, match="tail_weight"):
        BeastACTConfig(tail_weight=0.0)
    cfg = BeastACTConfig(
        tokenizer={"name": "beast", "num_basis": 10, "gripper_dims": (6, 13)}, cameras=("top", "angle")
    )
    assert ACTConfig.from_dict(cfg.to_dict()) == cfg
    with pytest.raises(ValueError, match="unknown"):
        ACTConfig.from_dict({"type": "act", "hiden_dim": 3})


def test_make_configs_presets_and_overrides():
    policy, train = make_configs("beast-act", preset="cpu", overrides={"lr": 3e-4, "policy.num_basis": 10})
    assert policy.hidden_dim == 128 and policy.num_basis == 10 and train.lr == 3e-4 and train.steps == 3000
    policy, _ = make_configs("act", preset="paper")
    assert policy.obs == "pixels" and policy.cameras == ("top",)
    with pytest.raises(ValueError, match="policy"):
        make_configs("diffusion")
    with pytest.raises(ValueError, match="preset"):
        make_configs("act", preset="huge")
    with pytest.raises(ValueError, match="hiden_dim"):
        make_configs("act", overrides={"hiden_dim": 3})
    with pytest.raises(ValueError, match="unknown"):
        make_configs("act", overrides={"policy.num_basis": 3})  # a BEAST-ACT field


def test_beast_act_velocity_continuity(demos_h5):
    model, ds = _make("beast-act", demos_h5, num_basis=6)
    model.eval()
    batch = ds.batch(np.arange(2))
    init, velocity = batch["prev_action"], torch.full((2, 14), 0.3)
    ctrl = model._decode(batch, torch.zeros(2, model.config.latent_dim))
    duration = CHUNK / model.config.control_hz
    tok = model.tokenizer
    start = tok.decode_continuous(
        ctrl, init_action=init, init_velocity=velocity, duration=duration, times=[0.0], derivative=1
    )
    torch.testing.assert_close(start[:, 0], velocity)
    chunk = model.predict_action_chunk(batch, init_action=init, init_velocity=velocity)
    torch.testing.assert_close(
        chunk, tok.decode_continuous(ctrl, init_action=init, init_velocity=velocity, duration=duration)
    )


@pytest.mark.parametrize("policy", ["act", "beast-act"])
def test_training_for_delay_reads_the_committed_actions_and_masks_the_rest(policy, demos_h5):
    extra = {"num_basis": 6} if policy == "beast-act" else {}
    model, ds = _make(policy, demos_h5, max_delay=4, **extra)
    batch = ds.batch(np.arange(0, len(ds), 7))
    torch.manual_seed(0)
    loss, _ = model(batch)
    loss.backward()
    assert float(model.committed_proj.weight.grad.abs().sum()) > 0  # the committed tokens take part in training
    model.eval()
    b = {k: v[:2] for k, v in batch.items()}
    z = torch.zeros(2, model.config.latent_dim)
    actions = b["action"][:, :4]
    garbage = actions.clone()
    garbage[:, 2:] += 5.0
    steps = torch.tensor([2, 2])
    with torch.no_grad():  # tokens past each sample's delay are masked: what they hold does not matter
        torch.testing.assert_close(model._decode(b, z, (actions, steps)), model._decode(b, z, (garbage, steps)))
        none = model.predict_action_chunk(b)
        torch.testing.assert_close(model.predict_action_chunk(b, committed=actions[:, :0]), none)
        assert not torch.allclose(model.predict_action_chunk(b, committed=actions[:, :3]), none)
    with pytest.raises(ValueError, match=r"`committed` expected at most max_delay = 4"):
        model.predict_action_chunk(b, committed=b["action"][:, :5])
    with pytest.raises(ValueError, match=r"`committed` expected shape \(2, d, 14\)"):
        model.predict_action_chunk(b, committed=actions[:1])
    with pytest.raises(ValueError, match="max_delay"):
        ACTConfig(chunk_size=10, max_delay=10)


@pytest.mark.parametrize("policy", ["act", "beast-act"])
def test_multi_task_data_gives_a_task_token_chosen_by_the_instruction(policy, demos_h5):
    extra = {"num_basis": 6} if policy == "beast-act" else {}
    single, ds = _make(policy, demos_h5, **extra)
    assert not hasattr(single, "task_embed") and single.token_pos.weight.shape[0] == 3
    assert single.config.language_from_data(("only one",)) == {}  # one task: ACT as published
    tasks = ("pick the cube", "insert the peg")
    assert single.config.language_from_data(tasks) == {"tasks": tasks}
    torch.manual_seed(0)
    model, _ = _make(policy, demos_h5, tasks=tasks, **extra)
    assert model.token_pos.weight.shape[0] == 4 and model.task_embed.weight.shape == (2, 32)
    model.eval()
    batch = {k: v[:2] for k, v in ds.batch(np.arange(2)).items() if k != "task"}
    a = model.predict_action_chunk({**batch, "task": [tasks[0], tasks[0]]})
    b = model.predict_action_chunk({**batch, "task": [tasks[0], tasks[1]]})
    assert torch.equal(a[0], b[0]) and not torch.allclose(a[1], b[1])  # the instruction selects the task
    loss, _ = model.train()({**ds.batch(np.arange(4)), "task": [tasks[k % 2] for k in range(4)]})
    loss.backward()
    assert model.task_embed.weight.grad.abs().sum() > 0
    model.eval()
    with pytest.raises(ValueError, match="trained on 2 tasks"):
        model.predict_action_chunk(batch)
    with pytest.raises(ValueError, match=r"'open the drawer'.*expected one of"):
        model.predict_action_chunk({**batch, "task": ["open the drawer", tasks[0]]})


@pytest.mark.parametrize("gripper_dims", [[6, 13], [6, -1]])
def test_beast_act_learns_declared_grippers(gripper_dims, demos_h5):
    """A declared gripper decodes through a threshold: its outputs learn from an L1 on their encoding.

    Before this term the decoded-action loss gave the gripper's outputs no gradient at all, and
    BEAST-ACT with ``gripper_dims=[6]`` scored 0 % on LIBERO-Object (its gripper never learned).
    """
    model, ds = _make("beast-act", demos_h5, num_basis=6, gripper_dims=gripper_dims)
    loss, info = model(ds.batch(np.arange(0, len(ds), 5)))
    loss.backward()
    rows = model.head.weight.grad.abs().sum(1)  # (D,): the gradient reaching each DoF's output
    assert rows[6] > 0 and rows[13] > 0 and info["l1_gripper_points"] > 0
    none, _ = _make("beast-act", demos_h5, num_basis=6)
    assert "l1_gripper_points" not in none(ds.batch(np.arange(8)))[1]
