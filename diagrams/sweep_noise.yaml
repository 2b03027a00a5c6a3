# Robustness to pixel noise: Gaussian, 0.25, 0.5 and 1 px standard deviation, on the first
# 300 random starts of the global sweep. The base is Example 2 with noise: the switching
# law finishes with the terminal phase (IBVS inside A0), and the stop threshold rises with
# the noise (twice the image error the noise alone gives: 0.0026, 0.0052, 0.0103).
# sweep_noise_no_terminal.yaml runs the switching law without the terminal phase.
base: example2_noise.yaml
trials: 300
seed: 0
laws: [switching, pbvs, ibvs, cbf, cbf_ibvs]
duration: 300
settle_time: 20.0            # s: converged this long, so that the final errors show where it settles
pixel_noise: [0.25, 0.5, 1.0]
start:
  max_angle_deg: 180
  distance: [0.5, 2.0]
  lateral: 0.1
