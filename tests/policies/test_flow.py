"""Flow and BEAST-Flow: the flow-matching math, shapes, the first control point, training, resume, evaluation."""

import csv

import numpy as np
import pytest
import torch

from beast import BeastTokenizer
from beast.action_space import ActionSpace
from beast.data import ChunkDataset, load_demonstrations
from beast.models.flow_matching import euler_sample, flow_path, sample_flow_times, time_embedding
from beast.policies import build_policy, fit_tokenizer, load_trained_policy
from beast.policies.flow import BeastFlowConfig, FlowConfig, FlowPolicy
from beast.training import make_configs

CHUNK = 16
TINY = {"d_model": 32, "n_layer": 2, "n_head": 4, "chunk_size": CHUNK, "dropout": 0.0}


def _make(demos_h5, policy="beast-flow", obs="state", **extra):
    cameras = ("top",) if obs == "pixels" else ()
    ds = ChunkDataset(load_demonstrations(demos_h5, cameras=cameras), CHUNK, cameras=cameras)
    fields = {**TINY, **({"num_basis": 6} if policy == "beast-flow" else {}), "obs": obs, **extra}
    cfg, _ = make_configs(policy, overrides={f"policy.{k}": v for k, v in fields.items()})
    cfg = cfg.updated(env_state_dim=ds.env_state_dim, image_size=ds.image_size or cfg.image_size)
    torch.manual_seed(0)
    model = build_policy(cfg, fit_tokenizer(cfg, ds))
    model.set_normalization(ds.stats())
    return model, ds


# ---------------------------------------------------------------- the math
@pytest.mark.parametrize("sampling", ["beta", "uniform", "logit_normal"])
def test_training_times_lie_in_the_unit_interval(sampling):
    t = sample_flow_times(200_000, sampling, generator=torch.Generator().manual_seed(0))
    assert t.shape == (200_000,) and t.dtype == torch.float32 and 0 <= t.min() and t.max() < 1
    expected_mean = {"beta": 1 - (0.001 + 0.999 * 0.6), "uniform": 0.5, "logit_normal": 0.5}[sampling]
    assert float(t.mean()) == pytest.approx(expected_mean, abs=3e-3)
    if sampling == "beta":  # pi0's Beta(1.5, 1) on the noise side: P(t < 0.5) = 1 - 0.5 ** 1.5 (up to the shift)
        assert float((t < 0.5).float().mean()) == pytest.approx(1 - 0.5**1.5, abs=5e-3)
    with pytest.raises(ValueError, match="`sampling` expected one of"):
        sample_flow_times(4, "cosine")


def test_path_and_its_velocity():
    g = torch.Generator().manual_seed(1)
    x0, x1, t = torch.randn(5, 3, 2, generator=g), torch.randn(5, 3, 2, generator=g), torch.rand(5, generator=g)
    xt, v = flow_path(x0, x1, t)
    torch.testing.assert_close(v, x1 - x0)
    torch.testing.assert_close(xt, x0 + t[:, None, None] * (x1 - x0))
    torch.testing.assert_close(flow_path(x0, x1, torch.zeros(5))[0], x0)
    torch.testing.assert_close(flow_path(x0, x1, torch.ones(5))[0], x1)


@pytest.mark.parametrize("steps", [1, 5, 10])
def test_euler_reaches_the_target_of_a_known_field(steps):
    g = torch.Generator().manual_seed(2)
    x0, target = (
        torch.randn(4, 6, 3, generator=g, dtype=torch.float64),
        torch.randn(4, 6, 3, generator=g, dtype=torch.float64),
    )
    # the straight field of a point target: v(x, t) = (target - x) / (1 - t); Euler is exact on it
    out = euler_sample(lambda x, t: (target - x) / (1 - t)[:, None, None], x0, steps)
    torch.testing.assert_close(out, target, rtol=0, atol=1e-12)
    # a constant field: x0 + c after any number of steps
    c = torch.randn(4, 6, 3, generator=g, dtype=torch.float64)
    torch.testing.assert_close(euler_sample(lambda x, t: c, x0, steps), x0 + c, rtol=0, atol=1e-12)
    seen = []
    euler_sample(lambda x, t: seen.append(t[0].item()) or torch.zeros_like(x), x0, steps)
    assert seen == pytest.approx([k / steps for k in range(steps)])
    with pytest.raises(ValueError, match="`num_steps` expected an integer >= 1"):
        euler_sample(lambda x, t: x, x0, 0)


def test_time_embedding():
    e = time_embedding(torch.tensor([0.0, 0.5, 1.0]), 16)
    assert e.shape == (3, 16) and torch.isfinite(e).all()
    torch.testing.assert_close(e[0], torch.cat([torch.zeros(8), torch.ones(8)]))
    assert not torch.allclose(e[1], e[2])
    with pytest.raises(ValueError, match="`dim` expected an even number"):
        time_embedding(torch.zeros(1), 7)


# ---------------------------------------------------------------- the policies
@pytest.mark.parametrize("policy", ["flow", "beast-flow"])
@pytest.mark.parametrize("obs", ["state", "pixels"])
def test_forward_backward_and_inference_shapes(policy, obs, demos_h5):
    model, ds = _make(demos_h5, policy, obs)
    L = CHUNK if policy == "flow" else 5
    assert model.config.num_generated_tokens == L
    batch = ds.batch(np.arange(0, len(ds), 7))  # includes padded chunks at the episode ends
    x1, weight = model.flow_targets(batch)
    assert x1.shape == weight.shape == (len(batch["qpos"]), L, 14)
    loss, info = model(batch)
    assert torch.isfinite(loss) and set(info) == {"mse"}
    assert 0.5 < loss.item() < 4  # E|x1 - x0|^2 per value at initialisation: about 1 + E[x1^2]
    loss.backward()
    grads = {n: p.grad for n, p in model.named_parameters()}
    assert all(g is not None for g in grads.values()), [n for n, g in grads.items() if g is None]
    model.eval()
    _, info = model(batch)
    assert set(info) == {"mse", "l1"} and 0 < info["l1"] < 10  # sampled chunks against the demonstrations
    small = {k: v[:2] for k, v in batch.items()}
    for steps in (1, 3):
        chunk, valid = model.predict_action_chunk(small, num_steps=steps, return_valid=True)
        assert chunk.shape == (2, CHUNK, 14) and chunk.dtype == torch.float32 and valid.all()
    noise = torch.randn(2, L, 14)
    torch.testing.assert_close(
        model.predict_action_chunk(small, noise=noise), model.predict_action_chunk(small, noise=noise)
    )
    with pytest.raises(ValueError, match="`noise` expected shape"):
        model.predict_action_chunk(small, noise=torch.randn(2, L + 1, 14))


@pytest.mark.parametrize("policy", ["flow", "beast-flow"])
def test_the_loss_is_zero_when_the_velocity_is_the_target(policy, demos_h5, monkeypatch):
    model, ds = _make(demos_h5, policy)
    batch = _batch(ds)
    x1, _ = model.flow_targets(batch)

    def exact(prefix, xt, t):  # x1 - x0 = (x1 - x_t) / (1 - t) on the linear path
        return (x1 - xt) / (1 - t)[:, None, None]

    monkeypatch.setattr(model, "velocity", exact)
    loss, info = model(batch)
    assert loss.item() < 1e-9 and info["mse"] < 1e-9
    monkeypatch.setattr(model, "velocity", lambda prefix, xt, t: exact(prefix, xt, t) + 0.1)
    assert model(batch)[0].item() == pytest.approx(0.01, rel=1e-4)


def _batch(ds, n=6):
    return ds.batch(np.linspace(0, len(ds) - 1, n).astype(int))


def test_padded_steps_carry_no_flow_loss(demos_h5):
    model, ds = _make(demos_h5, "flow")
    batch = ds.batch(np.arange(len(ds)))
    _, weight = model.flow_targets(batch)
    assert batch["action_is_pad"].any()
    assert torch.equal(weight[..., 0] == 0, batch["action_is_pad"])


@pytest.mark.filterwarnings("ignore::beast.tokenizer.GripperDataWarning")  # continuous data as "grippers"
@pytest.mark.parametrize("grippers", [(), (6, 13)])
def test_beast_flow_chunks_start_exactly_at_the_last_action(grippers, demos_h5, monkeypatch):
    model, ds = _make(demos_h5, "beast-flow", gripper_dims=grippers)
    assert model.config.num_generated_tokens == 6 - (not grippers)
    model.eval()
    batch = _batch(ds, 3)
    init = batch["prev_action"] + 0.05
    seen = {}
    decode = model.tokenizer.decode_continuous

    def spy(ctrl, *args, **kwargs):  # the policy's call (its inner call on NumPy views is not recorded)
        seen.setdefault("ctrl", ctrl)
        return decode(ctrl, *args, **kwargs)

    monkeypatch.setattr(model.tokenizer, "decode_continuous", spy)
    chunk = model.predict_action_chunk(batch, init_action=init)
    at_zero = decode(seen["ctrl"], init_action=init, times=[0.0])[:, 0]
    joints = [d for d in range(14) if d not in grippers]
    assert torch.equal(at_zero[:, joints], init[:, joints])  # bit for bit, whatever the flow generated
    assert torch.equal(chunk, decode(seen["ctrl"], init_action=init))
    # C1: the velocity at the start is the one given
    velocity = torch.full_like(init, 0.3)
    seen.clear()
    model.predict_action_chunk(batch, init_action=init, init_velocity=velocity)
    d0 = decode(seen["ctrl"], init_action=init, init_velocity=velocity, duration=CHUNK / 50, times=[0.0], derivative=1)
    torch.testing.assert_close(d0[:, 0, joints], velocity[:, joints])


def test_beast_flow_targets_are_the_control_points_after_the_fixed_one(demos_h5):
    model, ds = _make(demos_h5, "beast-flow")
    batch = _batch(ds)
    x1, weight = model.flow_targets(batch)
    ctrl = model.tokenizer.encode_continuous(batch["action"], init_action=batch["prev_action"])
    torch.testing.assert_close(x1, ctrl[:, 1:].float())
    assert torch.equal(weight, torch.ones_like(weight))


def test_beast_flow_decoded_action_term(demos_h5):
    model, ds = _make(demos_h5, "beast-flow", action_loss_weight=0.5)
    torch.manual_seed(3)
    loss, info = model(_batch(ds))
    assert set(info) == {"mse", "l1_actions"} and loss.item() == pytest.approx(
        info["mse"] + 0.5 * info["l1_actions"], rel=1e-5
    )


def test_the_first_chunk_starts_from_the_action_space_start_action(demos_h5):
    """Delta actions: zero motion (never the joints read as a delta); absolute: the pose it names."""
    model, ds = _make(demos_h5, "beast-flow")
    batch = _batch(ds, 2)
    batch["qpos"] = batch["qpos"][:, :10]
    delta = ActionSpace(kind="delta", gripper_dims=(6, 13), gripper_start=(0.5, 0.25))
    other = build_policy(model.config.updated(state_dim=10, action_space=delta), model.tokenizer).eval()
    noise = torch.randn(2, model.config.num_generated_tokens, 14)
    start = torch.zeros(2, 14)
    start[:, 6], start[:, 13] = 0.5, 0.25
    torch.testing.assert_close(
        other.predict_action_chunk(batch, noise=noise), other.predict_action_chunk(batch, start, noise=noise)
    )
    with pytest.raises(ValueError, match="the state has 10 values"):
        model.config.updated(state_dim=10)  # absolute 14-D actions cannot be read from 10 joints


def test_needs_a_matching_fitted_tokenizer():
    cfg = BeastFlowConfig(
        chunk_size=CHUNK, tokenizer={"name": "beast", "num_basis": 6}, env_state_dim=7, d_model=32, n_layer=1, n_head=4
    )
    with pytest.raises(ValueError, match="`tokenizer` expected a fitted BeastTokenizer"):
        FlowPolicy(cfg, None)
    with pytest.raises(ValueError, match="`tokenizer` expected a fitted BeastTokenizer"):
        FlowPolicy(cfg, BeastTokenizer(14, CHUNK, 7))
    with pytest.raises(ValueError, match="`tokenizer` expected a fitted tokenizer"):
        FlowPolicy(cfg, BeastTokenizer(14, CHUNK, 6))  # not fitted
    FlowPolicy(FlowConfig(chunk_size=CHUNK, env_state_dim=7, d_model=32, n_layer=1, n_head=4))  # Flow needs none


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"d_model": 30, "n_head": 4}, "`d_model`"),
        ({"flow_time_sampling": "cosine"}, "flow_time_sampling"),
        ({"num_flow_steps": 0}, "num_flow_steps"),
        ({"language": "gpt"}, "`language` expected one of"),
        ({"language": "clip"}, "`instruction` or `tasks` expected"),
    ],
)
def test_config_errors(kwargs, match):
    with pytest.raises((ValueError, TypeError), match=match):
        FlowConfig(**kwargs)


def test_config_errors_of_beast_flow():
    with pytest.raises(ValueError, match=r"`tokenizer\.num_basis` expected <="):
        BeastFlowConfig(chunk_size=10, tokenizer={"name": "beast", "num_basis": 12})
    with pytest.raises(ValueError, match="action_loss_weight"):
        BeastFlowConfig(action_loss_weight=-1.0)


def test_language_per_sample(demos_h5):
    model, ds = _make(demos_h5, "flow", tasks=["pick", "place"])
    batch = _batch(ds, 2)
    batch["task"] = ["pick", "place"]
    model.eval()
    noise = torch.randn(2, CHUNK, 14)
    a = model.predict_action_chunk(batch, noise=noise)
    batch["task"] = ["place", "pick"]
    b = model.predict_action_chunk(batch, noise=noise)
    assert not torch.allclose(a, b)
    batch["task"] = ["pick", "stack"]
    with pytest.raises(ValueError, match="instruction 'stack'"):
        model.predict_action_chunk(batch)


@pytest.mark.parametrize("policy", ["flow", "beast-flow"])
def test_trains_resumes_bit_identically_and_runs_as_a_controller(policy, demos_h5, tmp_path):
    from beast.training import train

    fields = {**TINY, "dropout": 0.1, **({"num_basis": 6} if policy == "beast-flow" else {}), "num_flow_steps": 3}
    overrides = {f"policy.{k}": v for k, v in fields.items()}
    overrides.update({"train.steps": 4, "train.save_every": 2, "train.batch_size": 4, "train.log_every": 1,
                      "train.val_episodes": 1, "train.val_every": 2})  # fmt: skip
    pcfg, tcfg = make_configs(policy, overrides=overrides)
    straight, stopped = tmp_path / "straight", tmp_path / "stopped"
    train(policy, demos_h5, straight, policy_config=pcfg, train_config=tcfg, progress=False)
    train(policy, demos_h5, stopped, policy_config=pcfg, train_config=tcfg, steps=2, progress=False)
    train(policy, demos_h5, stopped, resume=True, steps=4, progress=False)
    rows = [list(csv.DictReader((p / "metrics.csv").open())) for p in (straight, stopped)]
    keys = ("step", "loss", "grad_norm", "mse", "val_l1")  # all but the timings
    assert [[r[k] for k in keys] for r in rows[0]] == [[r[k] for k in keys] for r in rows[1]] and len(rows[0]) == 4
    assert rows[0][1]["val_l1"] and rows[0][3]["val_l1"]
    a, b = (load_trained_policy(p) for p in (straight, stopped))
    for (name, p), q in zip(a.model.state_dict().items(), b.model.state_dict().values(), strict=True):
        assert torch.equal(p, q), name
    assert isinstance(a.model, FlowPolicy) and a.model.config.num_flow_steps == 3
    assert (a.model.tokenizer is None) == (policy == "flow")
    ep = load_demonstrations(demos_h5)[0]
    obs = {"qpos": ep.qpos[0], "env_state": ep.env_state[0]}
    torch.manual_seed(0)
    first = a.predict_chunk(obs)
    a.reset()
    torch.manual_seed(0)
    assert first.shape == (CHUNK, 14) and np.array_equal(first, a.predict_chunk(obs))
