"""Latency per chunk of pi0-FAST's model with FAST tokens (``pi0_fast``) and BEAST tokens (``pi0_beast``), on this CPU.

Runs in the LeRobot 0.7 environment (``make test-lerobot`` builds it) on the tiny random PaliGemma of
``tests/tiny_paligemma.py`` (the real weights cannot be downloaded here), so the figures measure the
decoding schemes, not PaliGemma-3B. Both tokenizers are fitted on the demonstrations' actions,
standardised as LeRobot does (mean/std): FAST (this repository's FastProcessor: FAST's interface and
internals, vocabulary 1024, scale 10) and BEAST (N basis functions per DoF, 256 bins). An untrained
model never emits FAST's end marker, so pi0_fast's greedy decoding is capped at the length a trained
one would stop at: ``"Action: "``, the 95th percentile of FAST's tokens per chunk on the data, ``"|"``.
Prints a table and writes JSON::

    .venv-lerobot-0.7.1/bin/python plugins/lerobot/benchmarks/pi0_latency.py --data data/aloha_transfer_cube.h5
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
import tiny_paligemma


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", required=True, help="demonstrations (ACT HDF5 or LeRobot folder) for the tokenizers")
    parser.add_argument("--chunk-size", type=int, default=50)
    parser.add_argument("--num-basis", type=int, default=15)
    parser.add_argument("--repeats", type=int, default=10)
    parser.add_argument("--out", default="outputs/pi0_latency.json")
    args = parser.parse_args()
    torch.set_num_threads(1)
    tiny_paligemma.apply()

    from lerobot.configs.types import FeatureType, PolicyFeature
    from lerobot.policies.factory import make_pre_post_processors
    from lerobot.policies.pi0_fast.configuration_pi0_fast import PI0FastConfig
    from lerobot.policies.pi0_fast.modeling_pi0_fast import PI0FastPolicy
    from lerobot.utils.import_utils import register_third_party_plugins

    register_third_party_plugins()
    from lerobot_policy_beast.configuration_pi0_beast import PI0BeastConfig
    from lerobot_policy_beast.modeling_pi0_beast import PI0BeastPolicy

    from beast import BeastTokenizer
    from beast.data import load_demonstrations
    from beast.processing import FastProcessor

    episodes = load_demonstrations(args.data)
    actions = np.concatenate([ep.action for ep in episodes])
    qpos = np.concatenate([ep.qpos for ep in episodes])
    D, S, T = actions.shape[1], qpos.shape[1], args.chunk_size
    stats = {
        "action": {"mean": actions.mean(0), "std": np.maximum(actions.std(0), 1e-8)},
        "observation.state": {"mean": qpos.mean(0), "std": np.maximum(qpos.std(0), 1e-8)},
    }
    standardised = (actions - stats["action"]["mean"]) / stats["action"]["std"]
    windows = np.concatenate([
        np.lib.stride_tricks.sliding_window_view((ep.action - stats["action"]["mean"]) / stats["action"]["std"], T, 0)
        .transpose(0, 2, 1)[::5] for ep in episodes
    ])  # fmt: skip
    work = Path(tempfile.mkdtemp())
    text = _text_tokenizer(work / "paligemma")
    fast = FastProcessor.fit(windows, vocab_size=1024, scale=10.0)
    fast.save_pretrained(work / "fast")
    fast_lengths = np.array([len(t) for t in fast(windows)])
    beast = BeastTokenizer(D, T, args.num_basis).fit(standardised)
    features = {
        "observation.state": PolicyFeature(type=FeatureType.STATE, shape=(S,)),
        "observation.images.top": PolicyFeature(type=FeatureType.VISUAL, shape=(3, 480, 640)),
    }
    common = dict(chunk_size=T, n_action_steps=T, device="cpu", text_tokenizer_name=str(text),
                  input_features=features,
                  output_features={"action": PolicyFeature(type=FeatureType.ACTION, shape=(D,))})  # fmt: skip
    tensors = {k: {s: torch.as_tensor(v, dtype=torch.float32) for s, v in d.items()} for k, d in stats.items()}
    cap = int(np.percentile(fast_lengths, 95))
    rows = []
    variants = [
        ("pi0_fast", PI0FastConfig(**common, action_tokenizer_name=str(work / "fast"), trust_remote_code=True,
                                   validate_action_token_prefix=False,
                                   max_decoding_steps=2 + cap + 1), PI0FastPolicy),
        ("pi0_beast, autoregressive", PI0BeastConfig(**common, num_basis=args.num_basis, decoding="autoregressive",
                                                     tokenizer_json=json.dumps(beast.to_dict())), PI0BeastPolicy),
        ("pi0_beast, parallel", PI0BeastConfig(**common, num_basis=args.num_basis, decoding="parallel",
                                               tokenizer_json=json.dumps(beast.to_dict())), PI0BeastPolicy),
    ]  # fmt: skip
    rng = np.random.default_rng(0)
    obs = {
        "observation.state": torch.as_tensor(qpos[100], dtype=torch.float32),
        "observation.images.top": torch.as_tensor(rng.random((3, 480, 640)), dtype=torch.float32),
        "task": "transfer the cube",
    }
    for name, config, cls in variants:
        policy = cls(config, dataset_stats=stats).eval()
        pre, _ = make_pre_post_processors(config, dataset_stats=tensors)
        batch = pre(dict(obs))
        policy.reset()
        policy.predict_action_chunk(batch)  # warm-up
        times = []
        for _ in range(args.repeats):
            policy.reset()
            start = time.perf_counter()
            policy.predict_action_chunk(batch)
            times.append(time.perf_counter() - start)
        tokens = f"{np.mean(fast_lengths):.1f} (95th pct {cap})" if name == "pi0_fast" else str(beast.num_tokens)
        steps = 2 + cap + 1 if name == "pi0_fast" else (1 if "parallel" in name else 2 + beast.num_tokens + 1)
        ms = 1e3 * float(np.median(times))
        rows.append({"policy": name, "tokens_per_chunk": tokens, "backbone_passes": steps, "ms_per_chunk": ms,
                     "ms_min": 1e3 * min(times), "ms_max": 1e3 * max(times)})  # fmt: skip
    print(f"chunk {T} x {D} DoF; tiny PaliGemma {tiny_paligemma.WIDTH} x {tiny_paligemma.DEPTH}; one thread; "
          f"median of {args.repeats}")  # fmt: skip
    print(f"{'policy':28s} {'tokens per chunk':>22s} {'decoder passes':>15s} {'ms per chunk':>13s}")
    for r in rows:
        print(f"{r['policy']:28s} {r['tokens_per_chunk']:>22s} {r['backbone_passes']:>15d} {r['ms_per_chunk']:>13.1f}")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"chunk_size": T, "action_dim": D, "num_basis": args.num_basis, "rows": rows}, indent=1))
    print(f"wrote {out}")


def _text_tokenizer(folder: Path) -> Path:
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
    from test_with_lerobot import _tiny_paligemma_tokenizer

    return _tiny_paligemma_tokenizer(folder, size=2048)


if __name__ == "__main__":
    main()
