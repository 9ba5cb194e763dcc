"""``/diagnostics`` in the form ``diagnostic_updater`` produces (it is not on PyPI).

One ``diagnostic_msgs/DiagnosticArray`` per update, one ``DiagnosticStatus`` per task, named
``"<node name>: <task>"``, with the node's ``hardware_id`` and string key/values.
"""

from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

OK = DiagnosticStatus.OK
WARN = DiagnosticStatus.WARN
ERROR = DiagnosticStatus.ERROR
STALE = DiagnosticStatus.STALE


def _format(value) -> str:
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)


class DiagnosticsPublisher:
    """Publish task statuses of ``node`` on ``/diagnostics`` (diagnostic_updater's topic and QoS depth)."""

    def __init__(self, node, hardware_id: str):
        self.node = node
        self.hardware_id = hardware_id
        self.publisher = node.create_publisher(DiagnosticArray, "/diagnostics", 10)

    def status(self, task: str, level, message: str, values: dict[str, object]) -> DiagnosticStatus:
        return DiagnosticStatus(
            level=level,
            name=f"{self.node.get_name()}: {task}",
            message=message,
            hardware_id=self.hardware_id,
            values=[KeyValue(key=str(k), value=_format(v)) for k, v in values.items()],
        )

    def publish(self, statuses: list[DiagnosticStatus]) -> DiagnosticArray:
        array = DiagnosticArray()
        array.header.stamp = self.node.get_clock().now().to_msg()
        array.status = list(statuses)
        self.publisher.publish(array)
        return array
