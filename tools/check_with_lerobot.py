"""Check `acorn export --lerobot` outputs with LeRobot itself (run in a venv with lerobot installed).

    python tools/check_with_lerobot.py checkpoint EXPORTED_CKPT ACORN_CKPT   # prints the max chunk difference
    python tools/check_with_lerobot.py dataset EXPORTED_DATASET              # opens it with LeRobotDataset

`checkpoint` feeds the same seeded batch through LeRobot (from_pretrained + make_pre_post_processors
+ predict_action_chunk + postprocessor) and through acorn (needs acorn importable: PYTHONPATH=src)
and prints the largest absolute difference. Not part of the test suite: acorn does not depend on
LeRobot.
"""

from __future__ import annotations

import sys

import torch


def check_checkpoint(exported: str, ours: str) -> float:
    from lerobot.policies.act.modeling_act import ACTPolicy
    from lerobot.policies.factory import make_pre_post_processors

    policy = ACTPolicy.from_pretrained(exported).eval()
    pre, post = make_pre_post_processors(policy.config, pretrained_path=exported)
    shape = policy.config.input_features["observation.images.top"].shape
    gen = torch.Generator().manual_seed(0)
    obs = {"observation.state": torch.randn(2, 14, generator=gen) * 0.3,
           "observation.images.top": torch.rand(2, *shape, generator=gen)}
    with torch.no_grad():
        theirs = post(policy.predict_action_chunk(pre(dict(obs))))
    sys.path.insert(0, "src")
    from acorn.policy.checkpoint import load_act_policy

    mine = load_act_policy(ours).predict_action_chunk(obs)
    difference = float((theirs - mine).abs().max())
    print(f"chunk {tuple(theirs.shape)}: max |LeRobot - acorn| = {difference:.3g}")
    return difference


def _decode_with_pyav(video_path, timestamps, tolerance_s, backend=None):  # type: ignore[no-untyped-def]
    """Stand-in for LeRobot's decoder where neither torchcodec nor torchvision.io.VideoReader
    loads: PyAV decodes the frames at the given timestamps, with LeRobot's tolerance check."""
    import av

    with av.open(str(video_path)) as container:
        stream = container.streams.video[0]
        container.seek(int(min(timestamps) / stream.time_base), stream=stream, backward=True)
        loaded = []
        for frame in container.decode(stream):
            loaded.append((float(frame.pts * stream.time_base), frame.to_ndarray(format="rgb24")))
            if loaded[-1][0] >= max(timestamps):
                break
    frames = []
    for ts in timestamps:
        time, pixels = min(loaded, key=lambda item: abs(item[0] - ts))
        if abs(time - ts) >= tolerance_s:
            raise RuntimeError(f"no frame within {tolerance_s} s of {ts} in {video_path}")
        frames.append(torch.from_numpy(pixels).permute(2, 0, 1).float() / 255)
    return torch.stack(frames)


def check_dataset(root: str) -> None:
    import importlib.util

    import lerobot.datasets.lerobot_dataset as module
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    if importlib.util.find_spec("torchcodec") is None:
        module.decode_video_frames = _decode_with_pyav
        print("note: torchcodec missing, frames decoded with the PyAV stand-in")
    dataset = LeRobotDataset("acorn/export", root=root,
                             delta_timestamps={"action": [i / 50 for i in range(10)]})
    print(dataset)
    print("episodes", dataset.num_episodes, "frames", dataset.num_frames, "fps", dataset.fps)
    item = dataset[len(dataset) - 1]
    print("tasks:", list(dataset.meta.tasks.index), "episode 0:", dict(dataset.meta.episodes[0]))
    for key, value in item.items():
        print(f"  {key}: {tuple(value.shape) if hasattr(value, 'shape') else value!r}"
              f" {getattr(value, 'dtype', '')}")


if __name__ == "__main__":
    if sys.argv[1] == "checkpoint":
        sys.exit(0 if check_checkpoint(sys.argv[2], sys.argv[3]) <= 1e-5 else 1)
    check_dataset(sys.argv[2])
