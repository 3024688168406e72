"""`cartpend export`: write an SB3 MLP policy to the JSON file the rig crate evaluates in Rust."""

from __future__ import annotations

from cartpend.policies import export_policy

NAME = "export"
HELP = "write a stable-baselines3 MLP policy (PPO or SAC) to a small JSON file the Rust rig loop evaluates"
DESCRIPTION = (
    "Write the deterministic actor of MODEL.zip (PPO or SAC with MlpPolicy, saved by `cartpend train` with "
    "MODEL.json beside it) to a versioned JSON file: layer weights, biases and activations, the VecNormalize "
    "observation statistics if the model was trained with them, the observation option and its bounds, the "
    "action post-processing (PPO: clip to the action box; SAC: tanh, then rescale to the box) and the scaling "
    "to the amplifier command. `cartpend-rig deploy --policy FILE.json` runs it with no Python in the 200 Hz "
    "loop; `cartpend deploy --policy MODEL.zip` exports on the fly."
)


def add_arguments(p) -> None:
    p.add_argument("model", metavar="MODEL.zip", help="the SB3 model (MODEL.json, and MODEL.vecnormalize.pkl if used, beside it)")
    p.add_argument("--out", metavar="POLICY.json", default=None, help="output file (default: MODEL.policy.json beside the model)")


def run(args) -> int:
    out = export_policy(args.model, args.out)
    print(f"wrote {out}")
    return 0
