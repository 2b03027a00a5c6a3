# The arms as real arms are: 200 random starts that each arm reaches with room to move
# (a configuration of manipulability >= 0.1, 0.1 rad from its joint limits), on the 7-DOF arm7
# and on the UR5e-like arm, each with its camera mount calibrated exactly, off by 1 deg
# and 5 mm, and off by 3 deg and 15 mm (a random axis and direction per start). The
# scene, servo and gains of Example 2 on the arms (points 0.2-0.28 m ahead of the
# desired camera); the starts as in the global sweep, scaled alike: the rotation up to
# 180 deg, the camera 0.15-0.6 m from the target's centroid.
base: arm7_example2.yaml
robots: [arm7_example2.yaml, ur_example2.yaml]
trials: 200
seed: 0
laws: [switching]
duration: 300                 # s per trial at most
stop_error: 0.0002            # as in the global sweep
settle_time: 2.0              # s: a trial ends once converged (or holding for good) this long
hand_eye_error: [0.0, 1.0, 3.0]   # deg, with 5 mm per degree
hand_eye_translation_per_deg: 0.005
start:
  max_angle_deg: 180
  distance: [0.15, 0.6]       # m
  lateral: 0.1
