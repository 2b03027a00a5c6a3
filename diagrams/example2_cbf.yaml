# Example 2 of Chesi et al. (T-RO 2004), Fig. 3 (b)-(e), under the CBF law: PBVS (law (1))
# through a control-barrier-function safety filter that keeps every point controller.cbf.margin
# inside the image (drake_vs/core/barrier.py). Same start, target, gains and period.
camera:
  width: 320                  # px
  height: 200                 # px
  K: [[320, 0, 160], [0, 200, 100], [0, 0, 1]]   # true intrinsics (the paper's)
  pixel_noise: 0.0            # px
target:
  # The paper does not list its 8 points. These were drawn (seeded, rounded to cm) in a
  # 0.4 x 0.4 x 0.3 m box 0.8 m ahead of the desired camera and kept because they are
  # non-coplanar, in general position (full-rank 8-point system), inside A0 in the
  # desired view (>= 56 px from the border) and inside both initial views of Examples 1
  # and 2 (>= 19 px from the border, but for Example 1's fourth point: 5.6 px, in A1).
  points:
    - [0.05, -0.09, 0.66]
    - [-0.19, 0.13, 0.92]
    - [0.04, 0.09, 0.81]
    - [0.17, 0.13, 0.65]
    - [0.14, -0.19, 0.87]
    - [-0.13, 0.15, 0.81]
    - [-0.08, -0.03, 0.66]
    - [-0.15, 0.07, 0.84]
initial_camera:
  rotation: [0.3141592653589793, 2.5132741228718345, 0.3141592653589793]    # [pi/10, 4 pi/5, pi/10] rad
  position: [-0.6, -0.1, 1.5]                                              # [-60, -10, 150] cm
controller:
  law: cbf                    # PBVS, filtered
  period: 0.05                # s
  inner_band: 5               # A1 thickness, px
  outer_band: 5               # A2 thickness, px
  rotation_threshold: 0.1     # rad
  # Gains for which assumption 1 holds (the outer band, 5 px, is never less than the
  # largest per-tick image shift): at the start of Example 2 (|r| = 2.55 rad) a rotation
  # gain of 0.1 /s turns the camera 0.0128 rad per tick, about 4.1 px at f = 320 px; the
  # translation and backward gains move the points by less. Measured largest shifts:
  # 0.86 px in Example 1, 4.15 px in Example 2, 4.67 px in Example 2 with K_estimate.
  gains: {rotation: 0.1, translation: 0.15, backward: 0.2, image: 0.1}
  cbf:
    margin: 5                 # px: the outer band's width, which covers one tick's motion (assumption 1)
    alpha: 10                 # 1/s: dh/dt >= -alpha h; a point at 100 px/s (5 px a tick, the most
                              # assumption 1 allows) is slowed from 10 px beyond the margin on,
                              # the width of A1 + A2, where Table I acts
    depth_ratio: 3            # depths in [min Z* / 3, max Z* * 3] = [0.22, 2.76] m
  image_error: mean_norm      # eq. (2) without the square: exponential convergence
  stop_error: 0.001           # normalised units, about 0.3 px of mean image error
simulation:
  duration: 150               # s
  seed: 0
