"""``factorwind import``: a PX4 ULog, Blackbird flight, ROS 2 bag or CSV table → a flight log (format v1)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from factorwind.commands.options import add_encoding
from factorwind.errors import FactorwindError
from factorwind.outputs import OutputSet

NAME = "import"
HELP = "convert a PX4 ULog, Blackbird flight, ROS 2 bag or CSV table into a flight log (MCAP)"
DESCRIPTION = (
    "Convert the input's frames, units and times into flight-log format v1 (NED / FRD, SI, ns) and "
    "print what was found and what is missing. Formats: px4 (PX4 .ulg), blackbird (a Blackbird "
    "flight folder with data.hdf5 and stamped_groundtruth_imu.txt), ros2 (ROS 2 MCAP bag with "
    "sensor_msgs/Imu, nav_msgs/Odometry and an ESC topic), table (a CSV log whose columns, frames, units and "
    "quaternion convention a --map file declares; docs/examples/table-map.toml). See docs/importers.md."
)

FORMATS = ("px4", "blackbird", "ros2", "table")
# option -> the formats it applies to (argparse cannot scope options to a positional's value)
_FORMAT_OPTIONS = {
    "salvage": ("px4",),
    "topic": ("ros2",),
    "stamp": ("ros2",),
    "twist_frame": ("ros2",),
    "map": ("table",),
}
_DEPENDENCY = {"px4": "pyulog", "blackbird": "h5py", "ros2": "mcap-ros2-support", "table": "numpy"}


def add_arguments(p):
    p.add_argument("format", choices=FORMATS, help="input format")
    p.add_argument(
        "input", help="input file (px4: .ulg; ros2: .mcap bag or its folder; table: .csv) or folder (blackbird)"
    )
    p.add_argument("-o", "--output", required=True, help="flight log to write (MCAP)")
    p.add_argument(
        "--vehicle",
        help="vehicle file or bundled vehicle name to attach (blackbird: default blackbird-quad)",
    )
    add_encoding(p)
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.add_argument("--map", help="table: the map file (TOML) naming the columns of each topic, their frames and "
                                 "units (see docs/examples/table-map.toml)")
    p.add_argument(
        "--salvage",
        action="store_true",
        help="px4: import the complete messages of a cut-short or damaged log",
    )
    p.add_argument(
        "--topic",
        action="append",
        default=[],
        metavar="ROLE=TOPIC",
        help="ros2: the bag topic of a role (imu, odom, esc), e.g. --topic imu=/my/imu; "
        "repeat per role (default: found by message type)",
    )
    p.add_argument(
        "--stamp",
        choices=("header", "log"),
        default=None,
        help="ros2: time of a sample: its header.stamp (default) or the bag's log time",
    )
    p.add_argument(
        "--twist-frame",
        choices=("child", "parent"),
        default=None,
        help="ros2: frame of Odometry's twist: child_frame_id as the message "
        "definition says (default), or the parent frame as some drivers do",
    )


def _check_options(args) -> None:
    for option, formats in _FORMAT_OPTIONS.items():
        value = getattr(args, option)
        if value and args.format not in formats:
            flag = "--" + option.replace("_", "-")
            raise FactorwindError(
                f"{flag} applies to {' and '.join(formats)} only, not to {args.format}"
            )


def _topic_map(pairs: list[str]) -> dict[str, str]:
    topics = {}
    for pair in pairs:
        role, sep, topic = pair.partition("=")
        if not sep or not role or not topic:
            raise FactorwindError(f"--topic {pair!r}: expected ROLE=TOPIC, e.g. imu=/imu")
        topics[role] = topic
    return topics


def _importer(fmt: str):
    """The import function of ``fmt``, imported only now (each needs its own library)."""
    try:
        if fmt == "px4":
            from factorwind.importers.px4 import import_px4 as function
        elif fmt == "table":
            from factorwind.importers.table import import_table as function
        elif fmt == "blackbird":
            from factorwind.importers.blackbird import import_blackbird as function
        else:
            from factorwind.importers.ros2 import import_ros2 as function
    except ModuleNotFoundError as exc:
        raise FactorwindError(
            f"the {fmt} importer needs {_DEPENDENCY[fmt]} (pip install {_DEPENDENCY[fmt]}): {exc}"
        ) from None
    return function


def run(args):
    from factorwind.flightlog import default_encoding

    _check_options(args)
    if Path(args.output).resolve() == Path(args.input).resolve():
        raise FactorwindError(f"{args.output}: the output would overwrite the input; choose another name")
    with OutputSet() as outs:  # checked before the input is read, renamed into place once written
        output = outs.add(args.output, "-o")
        function = _importer(args.format)
        with default_encoding(args.encoding):
            report = _import(function, args, output)
    report.output = Path(args.output)
    print(json.dumps(report.as_dict(), indent=2) if args.json else report.text())
    print(f"wrote {report.output}", file=sys.stderr)
    return 0


def _import(function, args, output):
    if args.format == "table" and not args.map:
        raise FactorwindError("import table: --map MAP.toml is required (it names the columns, frames and units; "
                              "see docs/examples/table-map.toml)")
    if args.format == "table":
        report = function(args.input, output, args.map, args.vehicle)
    elif args.format == "px4":
        report = function(args.input, output, args.vehicle, salvage=args.salvage)
    elif args.format == "blackbird":  # its default vehicle is the bundled blackbird-quad
        vehicle = {} if args.vehicle is None else {"vehicle": args.vehicle}
        report = function(args.input, output, **vehicle)
    else:
        report = function(
            args.input,
            output,
            args.vehicle,
            topics=_topic_map(args.topic),
            stamp=args.stamp or "header",
            twist_frame=args.twist_frame or "child",
        )
    return report
