# The guarantee under a real camera's whole chain at once, as sweep_chain.yaml, on 1,000
# random starts of a seed (2026) that no other shipped sweep draws: 0.1 s of latency, 10 %
# of the frames lost, 2 % wrong matches and 0.25 px of noise; the switching law.
base: example2_noise.yaml
trials: 1000
seed: 2026
laws: [switching]
duration: 600
settle_time: 20.0            # s: converged this long, so that the final errors show where it settles
latency: [0.1]               # s
frame_drop: [0.1]
outliers: [0.02]
start:
  max_angle_deg: 180
  distance: [0.5, 2.0]
  lateral: 0.1
