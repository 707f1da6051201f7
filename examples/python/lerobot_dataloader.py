"""A readerlab demonstration set in a PyTorch DataLoader, through LeRobot (0.4.x), and a linear
behaviour-cloning policy fitted on it for one pass: what a LeRobot user does with a set from
``readerlab demos record``, unchanged (the set is in LeRobot's v3.0 layout).

    readerlab demos record --scenario scenarios/po_mountain_car.toml --source scripted --episodes 8 --out demos/car
    python examples/python/lerobot_dataloader.py demos/car

Needs ``lerobot`` and ``torch`` (tools/torch-env.sh installs both into ./.venv-torch).
"""

import argparse
import os

# The set is local: with a missing file LeRobot would try the Hub; offline, it says so at once.
os.environ.setdefault("HF_HUB_OFFLINE", "1")

import torch  # noqa: E402
from lerobot.datasets.lerobot_dataset import LeRobotDataset  # noqa: E402


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("set", help="a readerlab demonstration set's folder")
    parser.add_argument("--batch-size", type=int, default=64)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)

    # Any repo id will do for a local set: it only names the set in messages.
    dataset = LeRobotDataset("readerlab/local", root=args.set)
    loader = torch.utils.data.DataLoader(dataset, batch_size=args.batch_size, shuffle=True, generator=torch.Generator().manual_seed(args.seed))
    obs, act = dataset.meta.shapes["observation.state"][0], dataset.meta.shapes["action"][0]
    torch.manual_seed(args.seed)
    policy = torch.nn.Linear(obs, act)
    optimiser = torch.optim.Adam(policy.parameters(), lr=1e-2)
    frames, losses = 0, []
    for batch in loader:
        # A one-element feature (the mountain cars' action) comes as a scalar per frame.
        n = len(batch["index"])
        x, y = batch["observation.state"].reshape(n, obs), batch["action"].reshape(n, act)
        loss = torch.nn.functional.mse_loss(policy(x), y)
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()
        frames += len(batch["index"])
        losses.append(loss.item())
    print(
        f"{args.set}: {dataset.num_episodes} episodes, {frames} frames in {len(losses)} batches of "
        f"observation.state ({obs},) and action ({act},) "
        f"(task {batch['task'][0]!r}); behaviour-cloning loss {losses[0]:.4f} -> {losses[-1]:.4f}"
    )
    return frames, losses


if __name__ == "__main__":
    main()
