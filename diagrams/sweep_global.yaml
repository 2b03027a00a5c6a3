# The paper's conjecture of global convergence, measured: 1,000 random feasible starts
# (rotation axis uniform, angle uniform up to 180 deg, camera 0.5-2 m from the target's
# centroid, looking near it), exact calibration, no noise; each law on the same draws.
base: example2.yaml           # camera, target, controller (gains, bands) of Example 2
trials: 1000
seed: 0
laws: [switching, pbvs, ibvs]
duration: 200                 # s per trial at most
settle_time: 2.0              # s: a trial ends once converged (or holding for good) this long
start:
  max_angle_deg: 180
  distance: [0.5, 2.0]        # m
  lateral: 0.1
