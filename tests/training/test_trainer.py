"""The training stack: checkpoints, exact resume, crash safety, metrics, CLI, two-process DDP."""

import csv
import json
import os
import subprocess
import sys

import pytest
import torch

from beast.policies.pretrained import from_pretrained, latest_checkpoint
from beast.training import TrainConfig, lr_factor, make_configs, train

TINY = {
    "policy.hidden_dim": 32,
    "policy.n_heads": 4,
    "policy.dim_feedforward": 64,
    "policy.n_encoder_layers": 1,
    "policy.n_decoder_layers": 1,
    "policy.n_vae_encoder_layers": 1,
    "policy.chunk_size": 16,
    "policy.dropout": 0.1,  # exercises the seeded dropout
    "train.batch_size": 4,
    "train.log_every": 1,
    "train.warmup_steps": 2,
    "train.lr": 0.001,
}


def _configs(policy="beast-act", **extra):
    overrides = {**TINY, **({"policy.num_basis": 6} if policy == "beast-act" else {}), **extra}
    return make_configs(policy, overrides=overrides)


def _losses(run_dir):
    with open(run_dir / "metrics.csv") as fh:
        return [(int(float(r["step"])), float(r["loss"])) for r in csv.DictReader(fh)]


def test_lr_schedule():
    cfg = TrainConfig(steps=100, warmup_steps=10, final_lr_fraction=0.1)
    assert lr_factor(0, cfg) == pytest.approx(0.1) and lr_factor(9, cfg) == pytest.approx(1.0)
    assert lr_factor(10, cfg) == pytest.approx(1.0) and lr_factor(100, cfg) == pytest.approx(0.1)
    assert lr_factor(55, cfg) == pytest.approx(0.55)
    held = TrainConfig(steps=100, warmup_steps=10, hold_steps=20, final_lr_fraction=0.5)
    assert lr_factor(29, held) == 1.0 and lr_factor(30, held) == 1.0 and lr_factor(100, held) == pytest.approx(0.5)
    assert lr_factor(65, held) == pytest.approx(0.75)


@pytest.mark.parametrize("policy", ["act", "beast-act"])
def test_resume_continues_the_same_loss_curve(policy, demos_h5, tmp_path):
    pcfg, tcfg = _configs(policy, **{"train.steps": 6, "train.save_every": 3, "train.ema_decay": 0.9})
    straight = tmp_path / "straight"
    train(policy, demos_h5, straight, policy_config=pcfg, train_config=tcfg, progress=False)
    stopped = tmp_path / "stopped"
    train(policy, demos_h5, stopped, policy_config=pcfg, train_config=tcfg, steps=3, progress=False)
    assert latest_checkpoint(stopped).name == "step_0000003"
    train(policy, demos_h5, stopped, resume=True, steps=6, progress=False)
    assert _losses(stopped) == _losses(straight) and len(_losses(straight)) == 6
    a, b = from_pretrained(straight), from_pretrained(stopped)
    for (name, p), q in zip(a.state_dict().items(), b.state_dict().values(), strict=True):
        assert torch.equal(p, q), name


def test_crash_keeps_the_last_checkpoint_and_resume_matches(demos_h5, tmp_path, monkeypatch):
    from beast.policies.act import ACTPolicy

    pcfg, tcfg = _configs(**{"train.steps": 6, "train.save_every": 2})
    straight = tmp_path / "straight"
    train("beast-act", demos_h5, straight, policy_config=pcfg, train_config=tcfg, progress=False)

    calls = {"n": 0}
    original = ACTPolicy.forward

    def crash_at_step_5(self, batch):
        calls["n"] += 1
        if calls["n"] == 5:
            raise KeyboardInterrupt  # like a kill in the middle of a step
        return original(self, batch)

    monkeypatch.setattr(ACTPolicy, "forward", crash_at_step_5)
    crashed = tmp_path / "crashed"
    with pytest.raises(KeyboardInterrupt):
        train("beast-act", demos_h5, crashed, policy_config=pcfg, train_config=tcfg, progress=False)
    monkeypatch.setattr(ACTPolicy, "forward", original)
    assert latest_checkpoint(crashed).name == "step_0000004"
    assert not list((crashed / "checkpoints").glob(".*"))  # no half-written checkpoint left behind
    train("beast-act", demos_h5, crashed, resume=True, progress=False)
    assert _losses(crashed) == _losses(straight)


def test_run_folder_contents_and_guards(demos_h5, tmp_path):
    pcfg, tcfg = _configs(**{"train.steps": 4, "train.val_episodes": 1, "train.val_every": 2})
    run = tmp_path / "run"
    result = train("beast-act", demos_h5, run, policy_config=pcfg, train_config=tcfg, progress=False)
    assert result.step == 4 and len(result.history) == 4
    for name in ("config.json", "policy.json", "normalization.json", "metrics.csv", "tokenizer/tokenizer_config.json"):
        assert (run / name).is_file(), name
    saved = json.loads((run / "config.json").read_text())
    assert saved["policy"]["env_state_dim"] == 7 and saved["episodes"] == {"train": 3, "val": 1}
    assert (latest_checkpoint(run) / "model.safetensors").is_file()
    assert [r["step"] for r in result.history if "val_l1" in r] == [2, 4]
    with pytest.raises(ValueError, match="already holds a run"):
        train("beast-act", demos_h5, run, policy_config=pcfg, train_config=tcfg, progress=False)
    with pytest.raises(ValueError, match=r"no complete checkpoint|config\.json"):
        train("beast-act", demos_h5, tmp_path / "empty", resume=True, progress=False)
    with pytest.raises(ValueError, match="val_episodes"):
        bad = TrainConfig.from_dict({**tcfg.to_dict(), "val_episodes": 4})
        train("beast-act", demos_h5, tmp_path / "bad", policy_config=pcfg, train_config=bad, progress=False)


def test_train_config_errors():
    with pytest.raises(ValueError, match="amp"):
        TrainConfig(amp="fp8")
    with pytest.raises(ValueError, match="ema_decay"):
        TrainConfig(ema_decay=1.0)
    with pytest.raises(ValueError, match="steps"):
        TrainConfig(steps=0)
    with pytest.raises(ValueError, match="unknown"):
        TrainConfig.from_dict({"stpes": 3})
    assert TrainConfig.from_dict(TrainConfig(betas=(0.9, 0.95)).to_dict()) == TrainConfig(betas=(0.9, 0.95))


def _torchrun(*args):
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    cmd = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node", "2", "-m", "beast.cli"]
    return subprocess.run([*cmd, *args], capture_output=True, text=True, env=env, timeout=300)


@pytest.mark.slow
def test_two_process_data_parallel_training(demos_h5, tmp_path):
    run = tmp_path / "ddp"
    overrides = [f"{k}={v}" for k, v in TINY.items()] + ["policy.num_basis=6", "train.save_every=2"]
    args = ["train", "--policy", "beast-act", "--data", str(demos_h5), "--out", str(run), "--steps", "3"]
    proc = _torchrun(*args, *overrides)
    assert proc.returncode == 0, proc.stderr[-3000:]
    state = json.loads((latest_checkpoint(run) / "trainer_state.json").read_text())
    assert state["step"] == 3 and state["world_size"] == 2
    assert len(_losses(run)) == 3
    from_pretrained(run)  # the weights rank 0 wrote load as a plain module
