"""``radar-diffusion param list|get|set|describe NODE ...``: a running node's ROS parameters.

The stand-in for ``ros2 param`` where the ``ros2`` command is not installed (the PyPI wheels of
this package's virtual environment have none): the same four verbs on rclpy's parameter client,
with ``ros2 param``'s value syntax (YAML: ``0.4``, ``true``, ``[a, b]``); the client is
``ros/param_client.py``. Exit status 0 on success,
1 when the node refuses a value (with its reason), 2 when the node or the parameter is not found.
"""

from __future__ import annotations

import argparse

from . import CliError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    verbs = parser.add_subparsers(dest="verb", metavar="<verb>")
    verbs.required = True
    listing = verbs.add_parser("list", help="names of the node's parameters")
    get = verbs.add_parser("get", help="values of parameters")
    setting = verbs.add_parser("set", help="set a parameter (refused with the node's reason when invalid)")
    describe = verbs.add_parser("describe", help="type, description, ranges and read-only flag of parameters")
    for sub in (listing, get, setting, describe):
        sub.add_argument("node", help="node name, e.g. /radar_diffusion_node or /drone1/radar_diffusion_node")
        sub.add_argument("--timeout", type=float, default=10.0, help="seconds to wait for the node (default 10)")
    listing.add_argument("prefixes", nargs="*", help="only names starting with these")
    get.add_argument("names", nargs="+")
    setting.add_argument("name")
    setting.add_argument("value", help="YAML value as for 'ros2 param set': 0.4, true, 3, '[a, b]'")
    describe.add_argument("names", nargs="+")


def run(args: argparse.Namespace) -> int:
    from ..ros.param_client import ParameterClient, ParameterClientError

    try:
        with ParameterClient(args.node, args.timeout) as client:
            return _VERBS[args.verb](client, args)
    except ParameterClientError as exc:
        raise CliError(str(exc)) from None


def _list(client, args) -> int:
    for name in client.names():
        if not args.prefixes or name.startswith(tuple(args.prefixes)):
            print(f"  {name}")
    return 0


def _get(client, args) -> int:
    from ..ros.param_client import show_value

    for name, value, type_name in client.get(args.names):
        print(f"{name}: {show_value(value)} ({type_name})")
    return 0


def _set(client, args) -> int:
    from ..ros.param_client import show_value

    accepted, reason, value = client.set(args.name, args.value)
    if not accepted:
        print(f"Setting parameter failed: {reason}")
        return 1
    print(f"Set parameter successful: {args.name} = {show_value(value)}")
    return 0


def _describe(client, args) -> int:
    from ..ros.param_client import TYPE_NAMES

    for descriptor in client.describe(args.names):
        print(f"Parameter name: {descriptor.name}")
        print(f"  Type: {TYPE_NAMES.get(descriptor.type, 'not set')}")
        if descriptor.description:
            print(f"  Description: {descriptor.description}")
        print(f"  Read only: {'true (set at start-up only)' if descriptor.read_only else 'false'}")
        constraints = []
        for bounds in list(descriptor.floating_point_range) + list(descriptor.integer_range):
            constraints += [f"    Min value: {bounds.from_value}", f"    Max value: {bounds.to_value}"]
            if bounds.step:
                constraints.append(f"    Step: {bounds.step}")
        if descriptor.additional_constraints:
            constraints.append(f"    {descriptor.additional_constraints}")
        if constraints:
            print("  Constraints:")
            print("\n".join(constraints))
    return 0


_VERBS = {"list": _list, "get": _get, "set": _set, "describe": _describe}
