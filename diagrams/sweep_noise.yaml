# Robustness to pixel noise (Gaussian, 0.25, 0.5 and 1 px standard deviation) and to an
# occlusion hiding 1 point for 3 s, on the first 100 random starts of the global sweep. The stop
# error is raised to 0.005 (about 1.5 px of mean image error): below it, the noise.
base: example2.yaml
trials: 100
seed: 0
laws: [switching, pbvs, ibvs]
duration: 200
stop_error: 0.005
settle_time: 2.0
pixel_noise: [0.25, 0.5, 1.0]
lost_points: [0, 1]
feature_loss: {start: 5.0, duration: 3.0}
start:
  max_angle_deg: 180
  distance: [0.5, 2.0]
  lateral: 0.1
