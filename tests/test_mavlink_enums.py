"""The plain-int MAVLink values the planners, the path certificate and the writers use are
the ones pymavlink's common dialect (generated from common.xml) defines."""
from __future__ import annotations

from pymavlink.dialects.v20 import common

from plan_survey.mavlink import enums as mav


def test_every_value_matches_pymavlink():
    names = [n for n in vars(mav) if n.startswith(("MAV_FRAME_", "MAV_CMD_", "MAV_TYPE_",
                                                      "MAV_AUTOPILOT_"))]
    assert len(names) >= 20
    for name in names:
        assert getattr(mav, name) == getattr(common, name), name


def test_speed_types_and_command_names():
    assert mav.SPEED_TYPE_AIRSPEED == common.SPEED_TYPE_AIRSPEED
    assert mav.SPEED_TYPE_GROUNDSPEED == common.SPEED_TYPE_GROUNDSPEED
    assert mav.MAV_MOUNT_MODE_MAVLINK_TARGETING == common.MAV_MOUNT_MODE_MAVLINK_TARGETING
    assert mav.MAV_COMP_ID_CAMERA == common.MAV_COMP_ID_CAMERA
    for cmd, name in mav.COMMAND_NAMES.items():
        assert common.enums["MAV_CMD"][cmd].name == "MAV_CMD_" + name


def test_camera_commands_are_common_xml_ones():
    for cmd in (*mav.CAPTURE_COMMANDS, *mav.GIMBAL_COMMANDS):
        assert cmd in common.enums["MAV_CMD"], cmd
        assert mav.COMMAND_NAMES[cmd] == common.enums["MAV_CMD"][cmd].name[len("MAV_CMD_"):]
