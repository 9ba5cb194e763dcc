"""`radar-diffusion demo` (make demo): every frame accounted for, failing only when the node misbehaved."""

from __future__ import annotations

import json

import pytest

from radar_diffusion_ros.ros.demo import account_for_frames, settled


def status(received, processed, dropped=0, rejected=0, inference_ms=70.0, **extra) -> dict:
    return {
        "Frames received": str(received),
        "Frames processed": str(processed),
        "Frames dropped": str(dropped),
        "Frames rejected": str(rejected),
        "Inference latency p50 (ms)": f"{inference_ms:.2f}",
        **extra,
    }


def test_frames_dropped_by_the_latest_frame_policy_on_a_busy_cpu_are_not_a_failure():
    # The run the issue reports: 39 of 50 clouds; the node says why.
    account = account_for_frames(50, 39, status(50, 39, dropped=11, inference_ms=131.0), 0.1, load_average=7.2)
    assert account.ok and account.failure == ""
    assert account.lines[0] == "clouds received: 39 of 50 frames"
    assert "11 frames dropped by the node's latest-frame policy" in account.lines[1]
    assert (
        "CPU was too busy for 10 Hz" in account.lines[1]
        and "inference p50 131 ms for a 100 ms frame period" in (account.lines[1])
    )
    assert "load average 7.2" in account.lines[1]
    # Frames its keep-last-2 subscription replaced before the callback ran: also the busy CPU.
    account = account_for_frames(50, 45, status(45, 45), 0.1)
    assert account.ok and "5 frames never reached the node's callback" in account.lines[1]


@pytest.mark.parametrize(
    "sent, clouds, diagnostics, failure",
    [
        (50, 39, status(50, 39), "11 frames received by the node but never answered"),
        (50, 40, status(50, 45, dropped=5), "5 clouds published by the node never arrived here"),
        (50, 48, status(50, 48, rejected=2, **{"Last error": "bad frame: short"}), "2 valid simulated frames rejected"),
        (50, 0, status(50, 0), "no clouds received"),
        (50, 49, None, "1 of 50 frames without a cloud and no diagnostics from the node"),
    ],
)
def test_a_misbehaving_node_fails_the_demo_with_the_reason(sent, clouds, diagnostics, failure):
    account = account_for_frames(sent, clouds, diagnostics, 0.1)
    assert not account.ok and failure in account.failure, account


def test_all_frames_answered_without_diagnostics_is_fine():
    assert account_for_frames(5, 5, None, 0.1).ok


def test_diagnostics_are_read_once_the_node_has_handled_every_frame():
    assert not settled([], 50, 50)
    assert not settled([status(49, 49)], 49, 50)  # the last frame is still on its way
    assert settled([status(50, 39, dropped=11)], 39, 50)
    assert not settled([status(50, 39, dropped=11)], 38, 50)  # a cloud still in flight
    # Frames that never reached the node: settled once its counters stop moving.
    assert not settled([status(48, 48)], 48, 50)
    assert settled([status(48, 48), status(48, 48)], 48, 50)
    assert not settled([status(50, 45)], 45, 50)  # 5 frames neither processed nor dropped (yet)


@pytest.mark.ros
@pytest.mark.slow
def test_demo_runs_and_writes_its_summary_and_figures(tmp_path, capsys):
    from node_helpers import default_model

    from radar_diffusion_ros.cli import main

    default_model()
    out = tmp_path / "demo"
    status_code = main(["demo", "--frames", "6", "--rate", "5", "--out", str(out)])
    printed = capsys.readouterr()
    summary = json.loads((out / "summary.json").read_text())
    assert status_code == 0, (printed.out, printed.err)
    assert summary["frames_sent"] == 6 and summary["node_misbehaved"] is None
    assert summary["frames"][0] == f"clouds received: {summary['clouds_received']} of 6 frames"
    # Read while the stream was fresh: the node was not yet STALE ("no radar frames for ...").
    assert summary["node_status"]["level"] in ("0", "1") and "no radar frames" not in summary["node_status"]["message"]
    assert int(summary["node_status"]["Frames received"]) >= 1
    assert (out / "demo.png").stat().st_size > 10_000 and (out / "scan.png").stat().st_size > 10_000
    assert "beams with a return" in printed.out
