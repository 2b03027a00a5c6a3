# A real camera's chain: every law on the same 300 random starts of the global sweep,
# with the frame 0 to 150 ms old when it reaches the controller (camera.latency; the
# controller compensates what it assumes, the same), and 0, 2 % or 5 % of the points
# reported as wrong matches in each frame (camera.outliers), at 0.25 px of pixel noise.
# The base is Example 2 with noise: the terminal phase is on (terminal_error auto).
base: example2_noise.yaml
trials: 300
seed: 0
laws: [switching, pbvs, ibvs, cbf, cbf_ibvs]
duration: 300
settle_time: 20.0            # s: converged this long, so that the final errors show where it settles
pixel_noise: [0.25]
latency: [0.0, 0.05, 0.1, 0.15]
outliers: [0.0, 0.02, 0.05]
start:
  max_angle_deg: 180
  distance: [0.5, 2.0]
  lateral: 0.1
