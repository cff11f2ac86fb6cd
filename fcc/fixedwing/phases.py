"""The phases of a fixed-wing flight (FlightPathSetpoint.phase): who flies the aircraft in each.

- IDLE: on the ground, not going anywhere -- engine idle, brakes on;
- ROLL: the take-off roll -- full thrust, nose-wheel steering on the centreline, rotation at
  FW_ROT_SPD (fcc/fixedwing/control.py's ground laws);
- FLY: in the air -- the back-stepping cascade on (V, gamma, chi);
- FLARE: the last metres of a landing -- back-stepping on a shallowing path, engine idle;
- ROLLOUT: on the runway after touchdown -- engine idle, nose down, steering, brakes (or, on
  its belly, sliding to a stop);
- LAUNCH: in the hand before a hand launch -- motor off, wings level (fcc/fixedwing/launch.py);
- BALLISTIC: a parabolic flight's microgravity phase -- seed 003's feedback linearisation
  (fcc/fixedwing/parabolic.py) on the surfaces and throttle (fcc/fixedwing/parabola.py);
- TRACK: seed 000's manoeuvre -- its gain-scheduled LQR on a reference of (u, w) in time
  (fcc/fixedwing/track.py, fcc/fixedwing/gain_scheduled.py).
"""
IDLE, ROLL, FLY, FLARE, ROLLOUT, LAUNCH, BALLISTIC, TRACK = 0, 1, 2, 3, 4, 5, 6, 7
ON_RUNWAY = (IDLE, ROLL, ROLLOUT)
