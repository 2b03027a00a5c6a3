# Robustness to intrinsics errors: K_hat's focal lengths and principal point each off by
# up to +-5 %, +-10 % and +-20 % (uniform), on the first 100 random starts of the global sweep.
base: example2.yaml
trials: 100
seed: 0
laws: [switching, pbvs, ibvs, cbf, cbf_ibvs]
duration: 300
stop_error: 0.0002            # as in the global sweep
settle_time: 2.0
intrinsics_error: [0.05, 0.1, 0.2]
start:
  max_angle_deg: 180
  distance: [0.5, 2.0]
  lateral: 0.1
