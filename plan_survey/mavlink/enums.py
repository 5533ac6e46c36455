"""The few MAVLink enum values the mission builder writes (from common.xml).

Kept as plain ints so planners, the path certificate and writers need not import pymavlink
(its common dialect costs ~35 ms of every CLI run); tests/test_mavlink_enums.py checks each
value against pymavlink.
"""
MAV_FRAME_GLOBAL = 0
MAV_FRAME_MISSION = 2
MAV_FRAME_GLOBAL_RELATIVE_ALT = 3
MAV_FRAME_GLOBAL_INT = 5
MAV_FRAME_GLOBAL_RELATIVE_ALT_INT = 6
MAV_FRAME_GLOBAL_TERRAIN_ALT = 10
MAV_FRAME_GLOBAL_TERRAIN_ALT_INT = 11

MAV_CMD_NAV_WAYPOINT = 16
MAV_CMD_NAV_LOITER_UNLIM = 17
MAV_CMD_NAV_LOITER_TURNS = 18
MAV_CMD_NAV_LOITER_TIME = 19
MAV_CMD_NAV_RETURN_TO_LAUNCH = 20
MAV_CMD_NAV_LAND = 21
MAV_CMD_NAV_TAKEOFF = 22
MAV_CMD_NAV_LOITER_TO_ALT = 31
MAV_CMD_NAV_SPLINE_WAYPOINT = 82
MAV_CMD_DO_CHANGE_SPEED = 178
MAV_CMD_DO_MOUNT_CONTROL = 205
MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW = 1000
MAV_CMD_IMAGE_START_CAPTURE = 2000
MAV_CMD_VIDEO_START_CAPTURE = 2500
MAV_CMD_VIDEO_STOP_CAPTURE = 2501

#: DO_MOUNT_CONTROL param7: the mount follows the angles of MAVLink commands
MAV_MOUNT_MODE_MAVLINK_TARGETING = 2
#: the component id of a MAVLink camera (the simulator's camera answers on it)
MAV_COMP_ID_CAMERA = 100

#: the commands that take pictures or film (items.py writes them; counted by inspect)
CAPTURE_COMMANDS = (MAV_CMD_IMAGE_START_CAPTURE, MAV_CMD_VIDEO_START_CAPTURE,
                    MAV_CMD_VIDEO_STOP_CAPTURE)
GIMBAL_COMMANDS = (MAV_CMD_DO_MOUNT_CONTROL, MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW)

MAV_TYPE_FIXED_WING = 1
MAV_TYPE_QUADROTOR = 2
MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_AUTOPILOT_PX4 = 12

#: DO_CHANGE_SPEED param1: speed type
SPEED_TYPE_AIRSPEED = 0
SPEED_TYPE_GROUNDSPEED = 1

COMMAND_NAMES = {
    MAV_CMD_NAV_WAYPOINT: "NAV_WAYPOINT",
    MAV_CMD_NAV_RETURN_TO_LAUNCH: "NAV_RETURN_TO_LAUNCH",
    MAV_CMD_NAV_LAND: "NAV_LAND",
    MAV_CMD_NAV_TAKEOFF: "NAV_TAKEOFF",
    MAV_CMD_DO_CHANGE_SPEED: "DO_CHANGE_SPEED",
    MAV_CMD_DO_MOUNT_CONTROL: "DO_MOUNT_CONTROL",
    MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW: "DO_GIMBAL_MANAGER_PITCHYAW",
    MAV_CMD_IMAGE_START_CAPTURE: "IMAGE_START_CAPTURE",
    MAV_CMD_VIDEO_START_CAPTURE: "VIDEO_START_CAPTURE",
    MAV_CMD_VIDEO_STOP_CAPTURE: "VIDEO_STOP_CAPTURE",
}

#: Mission items a stock autopilot stores, by flavour, counted as on the wire (ArduPilot's
#: home at seq 0 included). docs/upload.md, "Mission capacity", gives the sources:
#: ArduPilot's StorageManager layout on Pixhawk-class boards with 16 KB FRAM gives 718
#: items to Copter and 724 to Plane and Rover (more with BRD_SD_MISSION on an SD card, or on
#: boards with larger storage); PX4's NUM_MISSIONS_SUPPORTED is 500 on NuttX boards since
#: v1.13 (2000 before, 65534 in SITL). ``--mission-capacity N`` states another figure.
MISSION_CAPACITY = {("ardupilot", "multirotor"): 718, ("ardupilot", "fixed-wing"): 724,
                    ("px4", "multirotor"): 500, ("px4", "fixed-wing"): 500}


def mission_capacity(flavour: str, vehicle_kind: str = "multirotor") -> int:
    """The stock mission capacity (items on the wire) of ``flavour`` for ``vehicle_kind``."""
    return MISSION_CAPACITY[(flavour, "fixed-wing" if vehicle_kind == "fixed-wing"
                             else "multirotor")]


def wire_item_count(n_items: int, flavour: str) -> int:
    """Items a mission of ``n_items`` occupies on the vehicle (ArduPilot adds home, seq 0)."""
    return int(n_items) + (1 if flavour == "ardupilot" else 0)
