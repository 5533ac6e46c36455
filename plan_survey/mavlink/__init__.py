"""The MAVLink room: everything the planner and the simulator know about the protocol.

* :mod:`.enums`: the few enum values missions are written with, as plain ints (no pymavlink
  import; a bottom-layer module that terrain, mission and io may use);
* :mod:`.defs`: the pymavlink v20 dialect, flavours, custom modes, result names, the wire
  form of a mission item (shared by the ground-station link and the simulator);
* the ground-station link in three layers, each a class on the one below:
  :mod:`.transport` (socket, framing, signing, telemetry, one retrying request helper),
  :mod:`.mission_protocol` (upload, download, clear, verified upload), :mod:`.commands`
  (COMMAND_LONG, arming, modes, start); :mod:`.link` joins them (``MavlinkLink``,
  ``connect``, uploads to several vehicles at once).

io (the CLI's upload) and sim (the simulator's vehicles and fleet runner) import from here;
this package imports neither. Nothing is imported at package level, so
``from plan_survey.mavlink import enums`` stays free of pymavlink.
"""
