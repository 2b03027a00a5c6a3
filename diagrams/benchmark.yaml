# The field-of-view servoing benchmark (drake-vs-benchmark): every law on every task.
# Tasks after Gans, Corke and Hutchinson, "Performance tests for visual servo control
# systems" (2002): each moves the camera off its goal pose C* (the world frame of its
# base scenario), turned about an axis, then moved; translations are in units of the
# goal's distance to the target's centroid (0.84 m in Example 2's scene), so a task
# means the same in any scene. Beside them, the paper's examples, random starts, and
# the fixed tasks again under each variant.
laws: [switching, pbvs, ibvs, cbf, cbf_ibvs, two_half_d, partitioned, vpc]
seed: 0
# One actuation budget for every law, laid over every base: the norms of the twist's
# rotation and translation, and their rates. Each law runs as fast as it allows at the
# speed drake-vs-benchmark --tune chose for it by one rule (benchmark_tuned.yaml), on
# starts of its own (tuning) that the benchmark does not use.
budget:
  max_twist: [0.2, 0.1]       # |omega| rad/s, |v| m/s
  max_acceleration: [2.0, 1.0]  # rad/s^2, m/s^2
tuned: benchmark_tuned.yaml
tuning:
  seed: 1                     # not the benchmark's seed: other random starts
  starts: 12
  gain_scales: [1, 2, 4, 8, 16, 32]   # speed paper's candidates (the laws' gains times these); fastest beside them
duration: 300                 # s per run at most
stop_error: 0.0002            # normalised units (about 0.06 px), as in the global sweep
settle_time: 2.0              # s: converged this long ends a run
tasks:
  # Rotation about the optical axis: IBVS retreats along it, at 180 deg to infinity.
  - {name: optical_axis_30, family: rotation about the optical axis, rotation_deg: 30}
  - {name: optical_axis_90, family: rotation about the optical axis, rotation_deg: 90}
  - {name: optical_axis_160, family: rotation about the optical axis, rotation_deg: 160}
  - {name: optical_axis_180, family: rotation about the optical axis, rotation_deg: 180}
  # A large rotation about an axis parallel to the image plane: the camera orbits the
  # target, looking at it, so that every point stays in view at the start; PBVS's
  # straight path turns the target out of the image on the way.
  - {name: orbit_y_60, family: rotation about an axis parallel to the image plane, rotation_deg: 60, axis: [0, 1, 0], about: target}
  - {name: orbit_x_60, family: rotation about an axis parallel to the image plane, rotation_deg: 60, axis: [1, 0, 0], about: target}
  - {name: orbit_y_90, family: rotation about an axis parallel to the image plane, rotation_deg: 90, axis: [0, 1, 0], about: target}
  - {name: pan_y_12, family: rotation about an axis parallel to the image plane, rotation_deg: 12, axis: [0, 1, 0]}
  # Translation: along the optical axis (approach from twice the distance, retreat from
  # half of it), and across it.
  - {name: approach, family: translation, translation: [0, 0, -1.0]}
  - {name: retreat, family: translation, translation: [0, 0, 0.3]}
  - {name: lateral, family: translation, translation: [0.25, 0, 0]}
  # The paper's examples, from their own starts.
  - {name: example1, family: the paper's examples, base: example1.yaml, from_base: true}
  - {name: example2, family: the paper's examples, base: example2.yaml, from_base: true}
  - {name: example2_khat, family: the paper's examples, base: example2_khat.yaml, from_base: true}
random:                       # general motion: the global sweep's starts
  family: general motion
  base: example2.yaml
  starts: 300
  start:
    max_angle_deg: 180
    distance: [0.5, 2.0]      # m
    lateral: 0.1
variants:                     # the fixed tasks again, each with one perturbation
  - {name: noise, pixel_noise: 0.5}             # px
  - {name: khat, intrinsics_error: 0.1}         # K_hat off by up to +-10 %
  - {name: latency, latency: 0.1}               # s from exposure to arrival
  - {name: outliers, outliers: 0.05}            # 5 % of the matches wrong
  # On the 7-DOF arm, in its scene (Example 2's, scaled by 0.3); the tasks of other
  # scenes are not run on it.
  - {name: arm7, bases: {example2.yaml: arm7_example2.yaml}}
quick:                        # drake-vs-benchmark --quick: a look in under two minutes
  tasks: [optical_axis_90, optical_axis_180, orbit_y_60, approach, retreat, example2]
  random_starts: 6
  variants: []
