# The paper's conjecture of global convergence, measured: 1,000 random feasible starts
# (rotation axis uniform, angle uniform up to 180 deg, camera 0.5-2 m from the target's
# centroid, looking near it), exact calibration, no noise; each law on the same draws.
base: example2.yaml           # camera, target, controller (gains, bands) of Example 2
trials: 1000
seed: 0
laws: [switching, pbvs, ibvs, cbf, cbf_ibvs, two_half_d, partitioned, vpc]
duration: 300                 # s per trial at most
# A trial has converged once its image error stays below 2e-4 (about 0.06 px) for
# settle_time: a rotation about the optical axis shows least in the image, and moves these
# points (0.2 normalised units from the axis on average) by 2e-4 per mrad.
stop_error: 0.0002
settle_time: 2.0              # s: a trial ends once converged (or holding for good) this long
start:
  max_angle_deg: 180
  distance: [0.5, 2.0]        # m
  lateral: 0.1
