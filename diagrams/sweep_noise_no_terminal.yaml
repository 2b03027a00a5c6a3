# sweep_noise.yaml for the switching law without the terminal phase (base example2.yaml):
# position-based to the end, on the essential matrix of 8 noisy points.
base: example2.yaml
trials: 300
seed: 0
laws: [switching]
duration: 300
settle_time: 20.0            # s: converged this long, so that the final errors show where it settles
pixel_noise: [0.25, 0.5, 1.0]
start:
  max_angle_deg: 180
  distance: [0.5, 2.0]
  lateral: 0.1
