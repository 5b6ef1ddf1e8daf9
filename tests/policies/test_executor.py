"""ChunkExecutor: replanning, init_action continuity, temporal ensembling, select_action."""

from types import SimpleNamespace

import numpy as np
import pytest
import torch
from torch import nn

from beast.action_space import DEFAULT_ACTION_SPACE, ActionSpace
from beast.policies import ChunkExecutor
from beast.policies.base import ChunkCapabilities


class _Recorder(nn.Module):
    """A fake policy: chunk k is ``init_action + (k * 100 + step)``; records every init_action."""

    def __init__(self, chunk_size=5, state_dim=3, action_dim=3, action_space=DEFAULT_ACTION_SPACE):
        super().__init__()
        self.config = SimpleNamespace(
            chunk_size=chunk_size, obs="state", state_dim=state_dim, env_state_dim=2, action_dim=action_dim,
            action_space=action_space,
        )  # fmt: skip
        self.w = nn.Parameter(torch.zeros(1))
        self.inits, self.batches, self.calls = [], [], 0

    def predict_action_chunk(self, batch, init_action=None, *, return_valid=False):
        self.inits.append(None if init_action is None else init_action.clone())
        self.batches.append(batch)
        if init_action is None:
            init_action = torch.zeros(1, self.config.action_dim)
        T = self.config.chunk_size
        offsets = self.calls * 100 + torch.arange(1, T + 1, dtype=torch.float32)[:, None]
        self.calls += 1
        chunk = init_action[:, None, :] + offsets  # (1, T, D)
        valid = torch.full((1,), getattr(self, "valid", True), dtype=torch.bool)
        return (chunk, valid) if return_valid else chunk


def _obs(q=0.0):
    return {"qpos": np.full(3, q), "env_state": np.zeros(2)}


def test_replans_and_passes_the_last_executed_action():
    model = _Recorder()
    ex = ChunkExecutor(model, replan_every=2)
    first = ex.predict_chunk(_obs(1.0))
    assert first.shape == (2, 3)
    torch.testing.assert_close(model.inits[0], torch.full((1, 3), 1.0))  # the joints at the start
    second = ex.predict_chunk(_obs(7.0))
    torch.testing.assert_close(model.inits[1][0], torch.as_tensor(first[-1], dtype=torch.float32))
    assert second[0, 0] == first[-1, 0] + 101
    ex.reset()
    ex.predict_chunk(_obs(3.0))
    torch.testing.assert_close(model.inits[-1], torch.full((1, 3), 3.0))


def test_select_action_executes_whole_chunks_by_default():
    model = _Recorder(chunk_size=4)
    ex = ChunkExecutor(model)
    actions = [ex.select_action(_obs()) for _ in range(8)]
    assert model.calls == 2 and all(a.shape == (3,) for a in actions)
    assert actions[4][0] == actions[3][0] + 101  # the second chunk started from the last executed action


def test_temporal_ensembling_averages_overlapping_predictions():
    model = _Recorder(chunk_size=3, state_dim=1, action_dim=1)
    model.config.env_state_dim = 1
    ex = ChunkExecutor(model, temporal_ensemble_coeff=0.5)
    obs = {"qpos": np.zeros(1), "env_state": np.zeros(1)}
    a0 = ex.predict_chunk(obs)
    assert a0.shape == (1, 1) and a0[0, 0] == 1.0  # one prediction: its first step
    a1 = ex.predict_chunk(obs)
    # step 1 is covered by chunk 0 (value 0 + 2) and chunk 1 (init a0 = 1, value 1 + 101)
    w = np.exp(-0.5 * np.arange(2))
    assert a1[0, 0] == pytest.approx((w[0] * 2 + w[1] * 102) / w.sum())
    for _ in range(3):
        ex.predict_chunk(obs)
    assert len(ex._arrived) == 3  # predictions older than the chunk are dropped


def test_checks_observations():
    ex = ChunkExecutor(_Recorder())
    with pytest.raises(ValueError, match="qpos"):
        ex.predict_chunk({"qpos": np.zeros(4), "env_state": np.zeros(2)})
    with pytest.raises(ValueError, match="env_state"):
        ex.predict_chunk({"qpos": np.zeros(3), "env_state": np.zeros(5)})
    with pytest.raises(ValueError, match="replan_every"):
        ChunkExecutor(_Recorder(), replan_every=6)


def test_match_velocity_passes_the_executed_velocity():
    class _WithVelocity(_Recorder):
        def predict_action_chunk(self, batch, init_action=None, init_velocity=None, *, return_valid=False):
            self.velocities = [*getattr(self, "velocities", []), init_velocity]
            return super().predict_action_chunk(batch, init_action, return_valid=return_valid)

    model = _WithVelocity()
    model.config.control_hz = 50.0
    ex = ChunkExecutor(model, replan_every=3, match_velocity=True)
    first = ex.predict_chunk(_obs())
    ex.predict_chunk(_obs())
    assert model.velocities[0] is None  # nothing executed yet
    torch.testing.assert_close(model.velocities[1][0], torch.as_tensor((first[-1] - first[-2]) * 50.0).float())


def test_first_chunk_starts_from_the_pose_the_action_space_names_and_task_is_passed():
    model = _Recorder(state_dim=3, action_dim=2, action_space=ActionSpace(state_index=(2, 0)))
    ex = ChunkExecutor(model)
    ex.predict_chunk({"qpos": np.array([1.0, 2.0, 3.0]), "env_state": np.zeros(2), "task": "open the drawer"})
    ex.predict_chunk(_obs())
    torch.testing.assert_close(model.inits[0], torch.tensor([[3.0, 1.0]]))
    assert model.inits[1].shape == (1, 2)
    assert model.batches[0]["task"] == ["open the drawer"] and "task" not in model.batches[1]


def test_first_chunk_of_delta_actions_starts_from_zero_motion_whatever_the_state_size():
    """Meta-World: a 4-D hand position and 4-D deltas; the hand position is never read as a delta."""
    space = ActionSpace(kind="delta", gripper_dims=(3,), gripper_start=(-1.0,))
    model = _Recorder(state_dim=4, action_dim=4, action_space=space)
    ex = ChunkExecutor(model, replan_every=2)
    ex.predict_chunk({"qpos": np.array([0.0, 0.6, 0.2, 1.0]), "env_state": np.zeros(2)})
    torch.testing.assert_close(model.inits[0], torch.tensor([[0.0, 0.0, 0.0, -1.0]]))


def test_an_invalid_delta_chunk_holds_still_with_the_gripper_as_commanded():
    space = ActionSpace(kind="delta", gripper_dims=(1,))
    model = _Recorder(state_dim=2, action_dim=2, action_space=space)
    model.valid = False
    ex = ChunkExecutor(model, replan_every=2)
    ex.last_action = torch.tensor([[0.5, 0.7]], dtype=torch.float64)
    chunk = ex.predict_chunk({"qpos": np.zeros(2), "env_state": np.zeros(2)})
    np.testing.assert_allclose(chunk, [[0.0, 0.7], [0.0, 0.7]])
    assert ex.invalid_chunks == 1


def test_the_batch_path_runs_the_same_code_for_several_robots():
    """next_actions / select_action_batch on tensors (the LeRobot plugin's path) equal the NumPy path per robot."""
    one, many = ChunkExecutor(_Recorder(), replan_every=2), ChunkExecutor(_Recorder(), replan_every=2)
    batch = {"qpos": torch.tensor([[1.0] * 3, [2.0] * 3]), "env_state": torch.zeros(2, 2)}
    first = many.next_actions(batch)
    assert first.shape == (2, 2, 3) and first.dtype == torch.float64
    np.testing.assert_array_equal(first[0].numpy(), one.predict_chunk(_obs(1.0)))
    actions = [many.select_action_batch(batch) for _ in range(3)]
    assert all(a.shape == (2, 3) for a in actions)
    torch.testing.assert_close(actions[0], first[:, 1] + 101)  # the next chunk continues from the last executed
    assert many.last_action.shape == (2, 3)
    many.next_actions({"qpos": torch.zeros(1, 3), "env_state": torch.zeros(1, 2)})  # one robot now: a new episode
    assert many.last_action.shape == (1, 3)


def test_a_start_action_hook_gives_the_first_chunk_its_start():
    model = _Recorder()
    ex = ChunkExecutor(model, start_action=lambda batch: batch["qpos"] * 0 - 5.0)
    ex.predict_chunk(_obs(1.0))
    torch.testing.assert_close(model.inits[0], torch.full((1, 3), -5.0))


def test_commit_lets_a_caller_that_runs_whole_chunks_keep_the_chain():
    """What LeRobot's chunk runners do: predict whole chunks, execute a part, commit it: the chain of replanning."""
    runner, stepper = _Recorder(), _Recorder()
    ex_runner, ex_step = ChunkExecutor(runner), ChunkExecutor(stepper, replan_every=2)
    batch = ex_runner._batch(_obs(1.0))
    for _ in range(3):
        chunk = ex_runner.predict_chunks(batch)  # (1, T, D), nothing executed
        ex_runner.commit(chunk[:, :2])
        ex_step.next_actions(batch)
    for a, b in zip(runner.inits, stepper.inits, strict=True):
        torch.testing.assert_close(a, b)
    torch.testing.assert_close(ex_runner.last_action, ex_step.last_action)
    with pytest.raises(ValueError, match=r"`actions` expected shape \(B, k >= 1, D\)"):
        ex_runner.commit(torch.zeros(1, 0, 3))


def test_a_queue_cleared_mid_chunk_continues_from_the_last_served_action():
    """LeRobot 0.7's drop_queued_actions clears the queue: the next chunk starts where the robot is."""
    model = _Recorder(chunk_size=5)
    ex = ChunkExecutor(model)
    served = [ex.select_action(_obs()) for _ in range(2)]
    ex._queue.clear()
    ex.select_action(_obs())
    torch.testing.assert_close(model.inits[-1][0], torch.as_tensor(served[-1], dtype=torch.float32))


# ---------------------------------------------------------------------------------------- inference delay
def _run(ex, steps, q=None, dim=3):
    """``steps`` actions; the observation's qpos is the step number (or ``q``)."""
    obs = lambda t: {"qpos": np.full(dim, float(t if q is None else q)), "env_state": np.zeros(2)}  # noqa: E731
    return np.stack([ex.select_action(obs(t)) for t in range(steps)])


def test_a_delayed_chunk_is_requested_early_and_the_committed_actions_come_from_the_current_one():
    """chunk k = init + k * 100 + (1..T): every executed action says which chunk and step it came from."""
    model = _Recorder(chunk_size=10)
    ex = ChunkExecutor(model, replan_every=4, inference_delay=2)
    actions = _run(ex, 12)[:, 0]
    # chunk 0 (from the pose 0) runs steps 0-3; chunk 1 is requested at step 2 (observation qpos = 2), from the
    # action executed at step 1, and takes over at step 4 from its step 2; and so on every 4 steps
    assert [b["qpos"][0, 0].item() for b in model.batches] == [0.0, 2.0, 6.0, 10.0]
    np.testing.assert_array_equal(actions[:4], [1, 2, 3, 4])
    np.testing.assert_array_equal(actions[4:8], 2 + 100 + np.arange(3, 7))  # init = action of step 1 (2)
    np.testing.assert_array_equal(actions[8:12], actions[5] + 200 + np.arange(3, 7))
    assert ex.switch_steps == [4, 8] and len(ex.request_seconds) == 4
    assert not ex.wants_observation()  # step 12: the next request is at 14
    # no delay: replanning every 4 steps, as predict_chunk does
    plain = _Recorder(chunk_size=10)
    ex0 = ChunkExecutor(plain, replan_every=4, strategy="ensemble", ensemble_coeff=0.0)
    assert len(_run(ex0, 8)) == 8


def test_whole_chunks_with_a_delay_run_the_rest_of_each_chunk():
    model = _Recorder(chunk_size=10)
    ex = ChunkExecutor(model, inference_delay=3)
    actions = _run(ex, 18)[:, 0]
    assert ex.switch_steps == [10, 17]  # chunk 0: 10 actions; the next ones from their step 3: 7 actions
    np.testing.assert_array_equal(actions[10:17], actions[6] + 100 + np.arange(4, 11))


def test_ensembling_averages_the_arrived_chunks_with_acts_weights():
    model = _Recorder(chunk_size=10)
    ex = ChunkExecutor(model, replan_every=4, inference_delay=2, strategy="ensemble", ensemble_coeff=0.5)
    actions = _run(ex, 6)[:, 0]
    first = 1 + np.arange(10.0)  # chunk 0: 1..10
    second = actions[1] + 100 + np.arange(1, 11.0)  # chunk 1 from step 2, init = the action of step 1
    w = np.exp(-0.5 * np.arange(2))
    np.testing.assert_allclose(actions[4], (w[0] * first[4] + w[1] * second[2]) / w.sum())


class _Spline(nn.Module):
    """A BEAST policy stand-in: its chunks are BEAST splines through fixed control points, from init_action."""

    def __init__(self, tokenizer, ctrl):
        super().__init__()
        self.config = SimpleNamespace(chunk_size=20, obs="state", state_dim=4, env_state_dim=2, action_dim=4,
                                      action_space=DEFAULT_ACTION_SPACE, control_hz=50.0)  # fmt: skip
        self.w, self.tokenizer, self.ctrl, self.calls = nn.Parameter(torch.zeros(1)), tokenizer, ctrl, 0
        self.capabilities = ChunkCapabilities(continuation=True)  # declared, as ChunkPolicy declares its own

    def predict_action_chunk(self, batch, init_action=None, *, return_valid=False):
        ctrl = torch.as_tensor(self.ctrl[self.calls % len(self.ctrl)][None], dtype=torch.float32)
        self.calls += 1
        chunk = self.tokenizer.decode_continuous(ctrl, init_action=init_action)
        return chunk, torch.ones(1, dtype=torch.bool)


def test_the_beast_strategy_continues_the_committed_actions_in_position_and_velocity(tokenizer, chunks):
    ctrl = tokenizer.encode_continuous(chunks[:6])
    D, K = 5, 10
    naive = ChunkExecutor(_Spline(tokenizer, ctrl), replan_every=K, inference_delay=D)
    beast = ChunkExecutor(_Spline(tokenizer, ctrl), replan_every=K, inference_delay=D, strategy="beast")
    a_naive = _run(naive, 30, q=0.0, dim=4)[:, :3]
    a_beast = _run(beast, 30, q=0.0, dim=4)[:, :3]
    np.testing.assert_array_equal(a_naive[:10], a_beast[:10])  # the first chunk is the same
    hz, T = 50.0, 20
    for switch in beast.switch_steps:  # the corrected chunk passes the last committed action with its velocity
        origin = switch - D
        new = beast._arrived[[o for o, _ in beast._arrived].index(origin)][1][0].numpy()[:, :3]
        np.testing.assert_allclose(new[D - 1], a_beast[switch - 1], atol=1e-9)
        u = np.array([D / T])
        v = (a_beast[switch - 1] - a_beast[switch - 2]) * hz
        fit = np.linalg.pinv(tokenizer._basis_np(tokenizer.times)) @ new
        np.testing.assert_allclose(tokenizer._basis_np(u, 1)[0] @ fit / (T / hz), v, atol=1e-6)
    jump = lambda a, s: np.abs(a[s] - a[s - 1]).mean()  # noqa: E731
    assert sum(jump(a_beast, s) for s in beast.switch_steps) < sum(jump(a_naive, s) for s in naive.switch_steps)


def test_asynchronous_execution_checks_its_settings(tokenizer):
    model = _Recorder(chunk_size=10)
    with pytest.raises(ValueError, match=r"`inference_delay` expected < replan_every = 4"):
        ChunkExecutor(model, replan_every=4, inference_delay=4)
    with pytest.raises(ValueError, match=r"< chunk_size / 2 = 5"):
        ChunkExecutor(model, inference_delay=5)
    with pytest.raises(ValueError, match="`strategy` expected one of"):
        ChunkExecutor(model, strategy="blend")
    with pytest.raises(ValueError, match="strategy 'beast' needs a policy that decodes BEAST splines"):
        ChunkExecutor(model, replan_every=4, strategy="beast")
    model.tokenizer = tokenizer  # a BEAST tokenizer it does not declare it continues: still refused (no probing)
    with pytest.raises(ValueError, match="strategy 'beast' needs a policy that decodes BEAST splines"):
        ChunkExecutor(model, replan_every=4, strategy="beast")
    del model.tokenizer
    with pytest.raises(ValueError, match="strategy 'rtc' needs a flow policy"):
        ChunkExecutor(model, replan_every=4, strategy="rtc")
    with pytest.raises(ValueError, match="does not combine"):
        ChunkExecutor(model, temporal_ensemble_coeff=0.01, strategy="beast")
    alias = ChunkExecutor(model, temporal_ensemble_coeff=0.5)  # one ensembling switch: the old name is its alias
    assert (alias.strategy, alias.ensemble_coeff, alias.replan_every) == ("ensemble", 0.5, 1)
    with pytest.raises(ValueError, match="call select_action"):
        ChunkExecutor(model, replan_every=4, inference_delay=2).predict_chunk(_obs())


def test_a_policy_trained_for_delay_is_given_the_committed_actions():
    class Trained(_Recorder):
        def predict_action_chunk(self, batch, init_action=None, *, committed=None, return_valid=False):
            self.committed.append(committed)
            return super().predict_action_chunk(batch, init_action, return_valid=return_valid)

    model = Trained(chunk_size=10)
    model.capabilities, model.committed = ChunkCapabilities(max_delay=3), []
    ex = ChunkExecutor(model, replan_every=4, inference_delay=2)
    actions = _run(ex, 8)[:, 0]
    assert model.committed[0] is None  # the first chunk is waited for: nothing committed
    np.testing.assert_array_equal(model.committed[1][0, :, 0], [3, 4])  # steps 2 and 3 of chunk 0: 3, 4
    np.testing.assert_array_equal(model.committed[1][0, :, 0], actions[2:4])  # what ran while it was computed
    with pytest.raises(ValueError, match=r"`inference_delay` expected <= the policy's max_delay = 3"):
        ChunkExecutor(model, replan_every=8, inference_delay=4)


def test_policies_declare_their_capabilities(demos_h5):
    from beast.policies import build_policy, fit_tokenizer
    from beast.training import make_configs

    small = {"policy.chunk_size": 10, "policy.env_state_dim": 7}
    found = {}
    for name, extra in [("act", {"policy.max_delay": 2}), ("beast-act", {}), ("beast-d", {}),
                        ("beast-d", {"policy.tokenizer": "binning"}), ("flow", {}), ("beast-flow", {})]:  # fmt: skip
        overrides = {**small, **extra}
        if name in ("beast-act", "beast-flow"):
            overrides["policy.num_basis"] = 6
        elif name == "beast-d" and "policy.tokenizer" not in extra:
            overrides["policy.tokenizer.num_basis"] = 6
        cfg, _ = make_configs(name, preset="cpu", overrides=overrides)
        from beast.data import ChunkDataset, load_demonstrations

        model = build_policy(cfg, fit_tokenizer(cfg, ChunkDataset(load_demonstrations(demos_h5), 10)))
        found[name + str(extra)] = model.capabilities
    caps = list(found.values())
    assert caps[0] == ChunkCapabilities(max_delay=2)  # ACT trained for delay
    assert caps[1] == ChunkCapabilities(continuation=True)  # BEAST-ACT
    assert caps[2] == ChunkCapabilities(continuation=True) and caps[3] == ChunkCapabilities()  # BEAST-D, binning
    assert caps[4] == ChunkCapabilities(guidance=True)  # Flow
    assert caps[5] == ChunkCapabilities(continuation=True, guidance=True)  # BEAST-Flow
