# The switching law as fast as its guarantee allows: speed fastest under the benchmark's
# budget (|omega| <= 0.2 rad/s, |v| <= 0.1 m/s, their rates <= 2 rad/s^2 and 1 m/s^2), on
# the 1,000 random starts of the global sweep, exact data: the guard of assumption 1 and
# the budget set the pace, not the gains.
base: example2.yaml
trials: 1000
seed: 0
laws: [switching]
duration: 300
stop_error: 0.0002
settle_time: 2.0
budget:
  max_twist: [0.2, 0.1]       # rad/s, m/s
  max_acceleration: [2.0, 1.0]  # rad/s^2, m/s^2
law_speeds:
  switching: {speed: fastest}
start:
  max_angle_deg: 180
  distance: [0.5, 2.0]
  lateral: 0.1
