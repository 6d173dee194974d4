"""The tea features' cost on one core: frames per second through the backbone, and the graph building
plus R-GCN time per 64-frame clip, each beside a raw limit measured in the same run.

    python benchmarks/feature_rate.py --model MODEL_DIR [--data DATASET] [--clips 20]

MODEL_DIR is a tea model trained with ``tlfd train tea --features``. With ``--data``, the clips
are the dataset's own segments (the first episodes'); without it, random frames at the model's size.

The raw limits: for the backbone, the same number of floating-point operations as its convolutions
done as one dense matrix product on one core (what the CPU can do at best in this process); for a
clip, its own duration at the dataset's 10 frames per second (real time: the policy reads one clip
of the last 64 frames at a time).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np


def backbone_flops(network, size: int, channels: int) -> float:
    """Multiply-adds x 2 of the backbone's convolutions and linear layers for one frame."""
    import torch

    total = 0.0

    def count(module, inputs, output):
        nonlocal total
        if isinstance(module, torch.nn.Conv2d):
            kh, kw = module.kernel_size
            total += 2.0 * output.numel() * module.in_channels * kh * kw / module.groups
        elif isinstance(module, torch.nn.Linear):
            total += 2.0 * module.in_features * module.out_features

    hooks = [m.register_forward_hook(count) for m in network.modules()
             if isinstance(m, (torch.nn.Conv2d, torch.nn.Linear))]
    with torch.no_grad():
        network(torch.zeros(1, channels, size, size))
    for hook in hooks:
        hook.remove()
    return total


def matmul_rate(seconds: float = 2.0) -> float:
    """FLOP/s of a dense float32 matrix product on one core."""
    import torch

    a, b = torch.randn(512, 512), torch.randn(512, 512)
    a @ b
    count, began = 0, time.perf_counter()
    while time.perf_counter() - began < seconds:
        a @ b
        count += 1
    return count * 2 * 512 ** 3 / (time.perf_counter() - began)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--model", type=Path, required=True)
    parser.add_argument("--data", type=Path, default=None)
    parser.add_argument("--clips", type=int, default=20)
    args = parser.parse_args()

    import torch

    from learning.perception.modeling_itr import FeatureModel, concatenate, episode_clips

    torch.set_num_threads(1)
    model = FeatureModel.load(args.model / "features")
    config = model.config
    if args.data is not None:
        from learning.demonstrations import load_dataset

        dataset = load_dataset(args.data, "tea")
        parts = []
        for episode in dataset.episodes:
            parts.append(episode_clips(episode, model.labels, config))
            if sum(len(p) for p in parts) >= args.clips:
                break
        clips = concatenate(parts)
        frames, backgrounds = clips.frames[:args.clips], clips.background[:args.clips]
        fps = dataset.fps
    else:
        rng = np.random.default_rng(0)
        frames = rng.integers(0, 255, (args.clips, config.clip_frames, config.image_size, config.image_size, 3),
                              dtype=np.uint8)
        backgrounds = frames[:, 0]
        fps = 10.0

    # Backbone: every clip's frames, one clip (64 frames) a batch, as the policy runs it.
    model.reduced_map(frames[0], backgrounds[0])
    began = time.perf_counter()
    maps = [model.reduced_map(f, b) for f, b in zip(frames, backgrounds)]
    backbone_s = time.perf_counter() - began
    rate = len(frames) * config.clip_frames / backbone_s
    flops = backbone_flops(model.backbone, config.image_size, config.input_channels)
    limit = matmul_rate()

    # Graph building, then the R-GCN on that one graph.
    graph_times, gcn_times, events, edges = [], [], [], []
    for reduced in maps:
        began = time.perf_counter()
        graph = model.graph(reduced)
        graph_times.append(time.perf_counter() - began)
        began = time.perf_counter()
        model.classify_graphs([graph])
        gcn_times.append(time.perf_counter() - began)
        events.append(len(graph.events))
        edges.append(len(graph.relation))
    clip_s = config.clip_frames / fps
    per_clip = np.median(graph_times) + np.median(gcn_times)
    print(f"backbone ({config.image_size}x{config.image_size}, {config.input_channels} input channels, "
          f"B={config.bottleneck}), one thread: {rate:.0f} frames/s; {flops / 1e6:.1f} MFLOP a frame, "
          f"{rate * flops / 1e9:.2f} GFLOP/s against {limit / 1e9:.2f} for a dense matrix product "
          f"(ratio {rate * flops / limit:.2f})")
    print(f"a {config.clip_frames}-frame clip: backbone {1000 * config.clip_frames / rate:.1f} ms, graph "
          f"{1000 * np.median(graph_times):.2f} ms ({np.mean(events):.0f} events, {np.mean(edges):.0f} edges), "
          f"R-GCN {1000 * np.median(gcn_times):.2f} ms (medians of {len(maps)} clips)")
    total = config.clip_frames / rate + per_clip
    print(f"a clip in all: {1000 * total:.0f} ms for {clip_s:.1f} s of video at {fps:g} fps "
          f"(real time: ratio {clip_s / total:.1f}x)")


if __name__ == "__main__":
    main()
