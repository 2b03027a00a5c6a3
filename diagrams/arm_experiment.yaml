# The experiment of Chesi et al. (Section IV-B, Fig. 4) as simulated here: the PA10-like arm,
# a 505 x 459 px camera whose intrinsics are only approximately known, bands of 5 and 12 px.
# The paper does not give the experiment's poses: the start is Example 2's (scaled by 0.3), which also reaches S3.
camera:
  width: 505                  # px
  height: 459                 # px
  K: [[600, 0, 252.5], [0, 600, 229.5], [0, 0, 1]]         # true intrinsics (a plausible 505 x 459 camera)
  K_estimate: [[630, 0, 245], [0, 580, 236], [0, 0, 1]]   # about 5 % off: "only approximately known"
  pixel_noise: 0.0            # px
  marker_radius: 0.003        # m: the spheres that mark the target points in Meshcat
target:
  # The points of the free-flying examples, scaled by 0.3. They were drawn (seeded) in a
  # 0.4 x 0.4 x 0.3 m box 0.8 m ahead of the desired camera and kept because they are
  # non-coplanar, in general position (full-rank 8-point system), inside A0 in the
  # desired view (>= 56 px from the border) and inside both initial views of Examples 1
  # and 2 (>= 19 px from the border, but for Example 1's fourth point: 5.6 px, in A1).
  points:
    - [0.015, -0.027, 0.198]
    - [-0.057, 0.039, 0.276]
    - [0.012, 0.027, 0.243]
    - [0.051, 0.039, 0.195]
    - [0.042, -0.057, 0.261]
    - [-0.039, 0.045, 0.243]
    - [-0.024, -0.009, 0.198]
    - [-0.045, 0.021, 0.252]
initial_camera:
  rotation: [0.3141592653589793, 2.5132741228718345, 0.3141592653589793]    # [pi/10, 4 pi/5, pi/10] rad
  position: [-0.18, -0.03, 0.45]   # the paper's c, times 0.3
controller:
  law: switching
  period: 0.05                # s
  inner_band: 5               # A1 thickness, px (the experiment's)
  outer_band: 12              # A2 thickness, px (the experiment's)
  rotation_threshold: 0.1     # rad
  # The arm examples' gains. The wider outer band (12 px) holds the largest per-tick
  # image shift at f = 600 px (measured 7.8 px), so assumption 1 holds.
  gains: {rotation: 0.1, translation: 0.045, backward: 0.060, image: 0.1}
  image_error: mean_norm      # eq. (2) without the square: exponential convergence
  stop_error: 0.001           # normalised units, about 0.3 px of mean image error
simulation:
  duration: 200               # s
  seed: 0
robot:
  # The robot in Drake's own vocabulary: model directives build the scene (the world
  # frame is W, the desired camera frame), the servo moves model_instance, and
  # camera_frame is its camera (+z the optical axis).
  directives:
    - add_model:
        name: pa10
        file: package://drake_vs_models/pa10/pa10.urdf   # the shipped PA10-like arm
    # Its base 0.5 m below the scene (image +y is down) and 0.35 m to its right, its
    # +z up: R_WB = [[0, -1, 0], [0, 0, -1], [1, 0, 0]], 120 deg about [1, -1, 1].
    - add_weld:
        parent: world
        child: pa10::base
        X_PC:
          translation: [0.35, 0.5, 0.22]                  # m
          rotation: !AngleAxis {angle_deg: 120.0, axis: [1.0, -1.0, 1.0]}
  model_instance: pa10
  camera_frame: pa10::camera  # 0.05 m beyond the flange
  gravity: [0.0, 9.81, 0.0]   # m/s^2 in W: down is the image's +y
  # initial_joints absent: inverse kinematics places the camera at initial_camera.
  plant:                      # Drake's MultibodyPlantConfig
    time_step: 0.025          # s (the control period is a multiple)
    discrete_contact_approximation: sap
  joint_stiffness: 4000.0     # PD gains of the position-controlled joints
  joint_damping: 400.0
