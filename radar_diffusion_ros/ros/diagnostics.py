"""``/diagnostics`` in the form diagnostic_updater publishes (diagnostic_updater is not on PyPI)."""

from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from ..monitor import Snapshot


def diagnostic_array(
    node, task: str, hardware_id: str, snapshot: Snapshot, extra: dict[str, str] | None = None
) -> DiagnosticArray:
    """One status named ``"<node name>: <task>"``, like diagnostic_updater.Updater."""
    status = DiagnosticStatus()
    status.level = bytes([snapshot.level])
    status.name = f"{node.get_name()}: {task}"
    status.message = snapshot.message
    status.hardware_id = hardware_id
    values = dict(snapshot.values)
    values.update(extra or {})
    status.values = [KeyValue(key=key, value=str(value)) for key, value in values.items()]
    array = DiagnosticArray()
    array.header.stamp = node.get_clock().now().to_msg()
    array.status = [status]
    return array
