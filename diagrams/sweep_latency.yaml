# Assumption 1 over the latency: 0.15 s from exposure to controller (3 ticks), exact data
# otherwise, on the 1,000 random starts of the global sweep; the switching law at the
# paper's gains, which the guard paces so that no point moves more than the outer band
# over any 4 ticks (the summary of every run says whether it held, on the true image).
base: example2.yaml
trials: 1000
seed: 0
laws: [switching]
duration: 300
stop_error: 0.0002
settle_time: 2.0
latency: [0.15]              # s
start:
  max_angle_deg: 180
  distance: [0.5, 2.0]
  lateral: 0.1
