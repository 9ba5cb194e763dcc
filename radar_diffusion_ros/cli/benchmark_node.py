"""``radar-diffusion benchmark-node``: sustained throughput and end-to-end latency of the live node.

radar_diffusion_node runs as a subprocess with the default model; simulated frames are published
at ``--rate`` Hz (default 10), stamped at publication. Measured in one run: clouds received,
drops, end-to-end latency (frame stamp -> cloud received here) p50/p95/max, the node's own stage
latencies from /diagnostics (transport = frame stamp -> subscription callback, handoff = callback
-> worker), and the pipeline alone in this process on the same frames at the same rate, in rounds
that alternate with the node's, so that the node's overhead beyond the pipeline (DDS both ways,
callbacks, worker hand-off) is their difference. Targets (2-core machine): no drops, p95
end-to-end <= 50 ms, overhead <= 5 ms p50.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from ..hardware import describe_cpu
from . import CliError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--rate", type=float, default=10.0, help="input frame rate in Hz (default 10)")
    parser.add_argument("--seconds", type=float, default=30.0, help="measured streaming time (default 30)")
    parser.add_argument("--warmup-frames", type=int, default=20)
    parser.add_argument(
        "--rounds", type=int, default=3, help="alternate node and pipeline-alone measurements this many times"
    )
    parser.add_argument("--model", type=Path, help="model (default: the packaged one)")
    parser.add_argument(
        "--node-param",
        action="append",
        default=[],
        metavar="NAME:=VALUE",
        help="a node parameter for this run (repeatable), e.g. --node-param threads:=1",
    )
    parser.add_argument("--out", type=Path, help="write the report (Markdown and JSON) here")


def node_file_parameters() -> dict:
    """The ``/**: ros__parameters`` of the parameters file the benchmarked node starts with."""
    import yaml

    from ..ros.streaming import params_file

    data = yaml.safe_load(params_file().read_text()) or {}
    return dict((data.get("/**") or {}).get("ros__parameters") or {})


def percentiles_ms(values) -> tuple[float, float, float]:
    values = np.asarray(values, dtype=np.float64) * 1e3
    if values.size == 0:
        return (float("nan"),) * 3
    return float(np.percentile(values, 50)), float(np.percentile(values, 95)), float(values.max())


def run(args: argparse.Namespace) -> int:
    from .. import resources
    from ..model.runner import ConsistencyRunner, ModelError
    from ..pipeline import RadarPipeline
    from ..radar.config import RadarConfig
    from ..ros.streaming import NodeProcess, StreamClient
    from .soak import simulated_frames

    if not args.rate > 0 or not args.seconds > 0:
        raise CliError("--rate and --seconds must be positive")
    config = RadarConfig.coloradar()
    waveform = config.waveform
    frames = simulated_frames(20, seed=5)
    model_path = args.model or resources.DEFAULT_MODEL

    node_parameters = {"model_path": str(model_path)} if args.model else {}
    for item in args.node_param:
        name, sep, value = item.partition(":=")
        if not sep or not name:
            raise CliError(f"--node-param takes NAME:=VALUE, got {item!r}")
        node_parameters[name] = value
    # The pipeline alone gets the node's inference settings: its parameters file, then --node-param.
    defaults = node_file_parameters()
    threads = int(node_parameters.get("threads", defaults.get("threads", 1)))
    spin_wait = str(node_parameters.get("spin_wait", defaults.get("spin_wait", False))).lower() == "true"
    providers = node_parameters.get(
        "execution_providers", defaults.get("execution_providers", ["CPUExecutionProvider"])
    )
    if isinstance(providers, str):
        import yaml

        providers = yaml.safe_load(providers)

    # The pipeline alone, in this process, on the same frames and at the same rate, with the node's
    # inference settings; measured in rounds that alternate with the node's so that both see the
    # same machine (a shared 2-core computer drifts by several ms within a minute).
    try:
        runner = ConsistencyRunner(model_path, threads=threads, spin_wait=spin_wait, providers=providers)
    except ModelError as exc:
        raise CliError(f"model: {exc}") from None
    pipeline = RadarPipeline(runner, config)

    def pipeline_alone(num_frames: int, warmup: int = 3) -> list[float]:
        durations = []
        next_start = time.perf_counter()
        for i in range(warmup + num_frames):
            # Paced like the node's input, so both see the same idle gaps between frames.
            time.sleep(max(0.0, next_start - time.perf_counter()))
            next_start += 1.0 / args.rate
            start = time.perf_counter()
            output = pipeline.process_samples(frames[i % len(frames)])
            if i >= warmup:
                durations.append(time.perf_counter() - start)
                for stage, value in output.timings_s.items():
                    alone_stages.setdefault(stage, []).append(value)
        return durations

    count = int(args.rate * args.seconds)
    rounds = max(1, min(args.rounds, count))
    node = NodeProcess(node_parameters)
    client = StreamClient(name="benchmark_client")
    alone, stamps, elapsed = [], [], 0.0
    alone_stages: dict[str, list[float]] = {}
    try:
        client.wait_for_node(120, node)
        client.stream(frames, waveform, args.rate, count=args.warmup_frames)
        client.wait_for_clouds(args.warmup_frames, 10)
        time.sleep(1.0)
        with client._lock:
            client.collected.clouds.clear()
        received_before = int((client.latest_diagnostics() or {}).get("Frames received", 0))
        dropped_before = int((client.latest_diagnostics() or {}).get("Frames dropped", 0))
        for r in range(rounds):
            alone += pipeline_alone(max(10, count // (2 * rounds)))
            in_round = count // rounds + (1 if r < count % rounds else 0)
            started = time.monotonic()
            stamps += client.stream(frames, waveform, args.rate, count=in_round)
            client.wait_for_clouds(len(stamps), 10)
            elapsed += time.monotonic() - started
        time.sleep(1.5)  # one more diagnostics period
        diagnostics = client.latest_diagnostics() or {}
        clouds = list(client.collected.clouds)
    finally:
        client.close()
        node.stop()

    sent = {round(s, 6) for s in stamps}
    latencies = [c.received_s - c.stamp_s for c in clouds if round(c.stamp_s, 6) in sent]
    e2e = percentiles_ms(latencies)
    pipe = percentiles_ms(alone)
    dropped = int(diagnostics.get("Frames dropped", 0)) - dropped_before
    received = int(diagnostics.get("Frames received", 0)) - received_before
    overhead_p50 = e2e[0] - pipe[0]
    try:
        own_overhead = sum(
            float(diagnostics[f"{stage} latency p50 (ms)"]) for stage in ("Transport", "Handoff", "Publish")
        )
    except (KeyError, ValueError):
        own_overhead = None
    stage_rows = []
    for stage in ("Transport", "Handoff", "Decode", "Rah", "Inference", "Points", "Publish", "End-to-end"):
        key = f"{stage} latency"
        if f"{key} p50 (ms)" in diagnostics:
            stage_rows.append(
                f"| node: {stage.lower()} | {diagnostics[f'{key} p50 (ms)']} | {diagnostics[f'{key} p95 (ms)']} | {diagnostics[f'{key} max (ms)']} |"
            )
    lines = [
        f"radar_diffusion_node at {args.rate:g} Hz input for {args.seconds:g} s ({count} frames), model {Path(model_path).name}, "
        f"{describe_cpu()}, onnxruntime {runner.provider_spec}, {threads} threads{', spinning' if spin_wait else ''}",
        "",
        f"- clouds received: {len(latencies)} of {count} frames sent; node counted {received} received, {dropped} dropped",
        f"- sustained output rate: {len(latencies) / elapsed:.2f} Hz",
        "",
        "| latency | p50 (ms) | p95 (ms) | max (ms) |",
        "| --- | ---: | ---: | ---: |",
        f"| end to end (stamp -> cloud at subscriber) | {e2e[0]:.1f} | {e2e[1]:.1f} | {e2e[2]:.1f} |",
        f"| pipeline alone (decode + RAH + inference + points, same frames and rate, this process) | {pipe[0]:.1f} | {pipe[1]:.1f} | {pipe[2]:.1f} |",
        *(
            "| alone: {} | {:.2f} | {:.2f} | {:.2f} |".format(stage, *percentiles_ms(alone_stages[stage]))
            for stage in ("decode", "rah", "inference", "points")
            if stage in alone_stages
        ),
        *stage_rows,
        "",
        f"Node overhead beyond the pipeline (p50 end to end - p50 pipeline alone): {overhead_p50:.1f} ms"
        + (
            f"; the node's own transport + handoff + publish p50: {own_overhead:.1f} ms"
            if own_overhead is not None
            else ""
        ),
        f"Targets: no drops ({'met' if dropped == 0 and len(latencies) == count else 'NOT met'}), "
        f"p95 end to end <= 50 ms ({'met' if e2e[1] <= 50 else 'NOT met'}), overhead <= 5 ms p50 ({'met' if overhead_p50 <= 5 else 'NOT met'})",
    ]
    text = "\n".join(lines)
    print(text)
    if args.out:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "benchmark_node.md").write_text(text + "\n")
        report = {
            "rate_hz": args.rate,
            "frames": count,
            "clouds": len(latencies),
            "dropped": dropped,
            "end_to_end_ms": e2e,
            "pipeline_ms": pipe,
            "overhead_p50_ms": overhead_p50,
            "node_transport_handoff_publish_p50_ms": own_overhead,
            "rounds": rounds,
            "diagnostics": diagnostics,
        }
        (args.out / "benchmark_node.json").write_text(json.dumps(report, indent=2))
    return 0
