"""ROS 2 message types for Eclipse Cyclone DDS peers, with exactly ROS 2's DDS type names
(``sensor_msgs::msg::dds_::JointState_``) and ``@final`` (XCDR1, what ROS 2's RMWs and rustdds
use), plus helpers to build values and the flystand QoS. Shared by the ``cyclone_*.py`` peers;
other peers can ``from cyclone_types import *`` (with ``tests/python`` on ``sys.path``).
"""

import dataclasses
import typing
from dataclasses import dataclass

from cyclonedds.core import Policy, Qos
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.annotations import final
import cyclonedds.idl.types as t
from cyclonedds.util import duration


@dataclass
@final
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: t.int32
    nanosec: t.uint32


@dataclass
@final
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time
    frame_id: str


@dataclass
@final
class JointState(IdlStruct, typename="sensor_msgs::msg::dds_::JointState_"):
    header: Header
    name: t.sequence[str]
    position: t.sequence[t.float64]
    velocity: t.sequence[t.float64]
    effort: t.sequence[t.float64]


@dataclass
@final
class Vector3(IdlStruct, typename="geometry_msgs::msg::dds_::Vector3_"):
    x: t.float64
    y: t.float64
    z: t.float64


@dataclass
@final
class Vector3Stamped(IdlStruct, typename="geometry_msgs::msg::dds_::Vector3Stamped_"):
    header: Header
    vector: Vector3


@dataclass
@final
class Wrench(IdlStruct, typename="geometry_msgs::msg::dds_::Wrench_"):
    force: Vector3
    torque: Vector3


@dataclass
@final
class WrenchStamped(IdlStruct, typename="geometry_msgs::msg::dds_::WrenchStamped_"):
    header: Header
    wrench: Wrench


@dataclass
@final
class WingStroke(IdlStruct, typename="fly_msgs::msg::dds_::WingStroke_"):
    max_rad: t.float64
    min_rad: t.float64
    mean_rad: t.float64
    total_rad: t.float64
    phase_rad: t.float64


@dataclass
@final
class StrokeEstimate(IdlStruct, typename="fly_msgs::msg::dds_::StrokeEstimate_"):
    header: Header
    cycle: t.uint64
    cycle_start: Time
    frequency_hz: t.float64
    left: WingStroke
    right: WingStroke
    lift_n: t.float64
    torque_yaw_nm: t.float64
    torque_pitch_nm: t.float64
    samples_used: t.uint32
    samples_missing: t.uint32
    valid: bool
    commands_before_start: t.uint64
    last_command_stamp: Time


@dataclass
@final
class String(IdlStruct, typename="std_msgs::msg::dds_::String_"):
    data: str


TYPES = {
    c.__name__: c
    for c in (JointState, Vector3Stamped, WrenchStamped, StrokeEstimate, Header, Time, String)
}


def zero(tp):
    """The zero value of a field type (nested structs recursively)."""
    if dataclasses.is_dataclass(tp):
        return make(tp, {})
    base = typing.get_args(tp)[0] if typing.get_origin(tp) is typing.Annotated else tp
    if typing.get_origin(base) in (list, typing.Sequence) or base in (list,):
        return []
    return base()


def make(cls, data):
    """An instance of ``cls`` from a dict; missing fields are zero (like ``ros2 topic pub``)."""
    unknown = set(data) - {f.name for f in dataclasses.fields(cls)}
    if unknown:
        raise SystemExit(f"{cls.__name__}: unknown fields {sorted(unknown)}")
    kw = {}
    for f in dataclasses.fields(cls):
        if f.name not in data:
            kw[f.name] = zero(f.type)
        elif dataclasses.is_dataclass(f.type):
            kw[f.name] = make(f.type, data[f.name])
        else:
            kw[f.name] = data[f.name]
    return cls(**kw)


def qos(depth):
    return Qos(
        Policy.Reliability.Reliable(duration(seconds=1)),
        Policy.Durability.Volatile,
        Policy.History.KeepLast(depth),
    )
