"""What both sides of every link speak: the small shared vocabulary.

The FCC, the simulator, the ground-station tools, the launcher and the
vision computer talk MAVLink to one another; this package holds what they
must agree on, and nothing else:

- :mod:`vocab.modes` -- flight modes in PX4's ``custom_mode`` encoding;
- :mod:`vocab.mission_items` -- the mission item model and its frames;
- :mod:`vocab.geodesy` -- the home position and the NED <-> geodetic model;
- :mod:`vocab.atmosphere` -- gravity and the standard atmosphere with altitude (seed 001's);
- :mod:`vocab.ports` -- the port of every link, per instance;
- :mod:`vocab.hil_codec` -- fast framing of the PX4 simulator API messages;
- :mod:`vocab.pacing` -- the ``--speed`` argument every program takes;
- :mod:`vocab.aero` -- a fixed-wing's stability-axis aerodynamics (the simulator's truth, the
  FCC's model-based control);
- :mod:`vocab.params` -- parameter declarations and the FCC's parameter table as JSON metadata
  (vocab/fcc_parameters.json) for the ground tools;
- :mod:`vocab.sysid` -- DO_SYSID's axis and signal numbering.

It imports none of the programs (fcc, sim_bridge, gcs_tools, sitl,
companion): they import it, and not one another's internals.
"""
