# Example 2 of Chesi et al. on a UR5e-like 6-DOF arm (the shipped ur_like: UR5e's
# published kinematic parameters, every joint +-2 pi but the elbow's +-pi), with the servo
# and the scene of arm_example2.yaml: the same images. A wrist that turns +-2 pi reaches a
# pose in several turns: the start takes the one nearest the middle of each range, on
# the branch that keeps the most room from the wrist singularity along the servo's way.
camera:
  width: 320                  # px
  height: 200                 # px
  K: [[320, 0, 160], [0, 200, 100], [0, 0, 1]]   # true intrinsics (the paper's)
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
  inner_band: 5               # A1 thickness, px
  outer_band: 5               # A2 thickness, px
  rotation_threshold: 0.1     # rad
  # Gains of the free-flying examples (translation and backward times 0.3), for which
  # assumption 1 holds (the outer band, 5 px, is never less than the
  # largest per-tick image shift): at the start of Example 2 (|r| = 2.55 rad) a rotation
  # gain of 0.1 /s turns the camera 0.0128 rad per tick, about 4.1 px at f = 320 px; the
  # translation and backward gains move the points by less. Measured largest shifts:
  # on the PA10-like arm, 0.85 px in Example 1 and 4.10 px in Example 2.
  gains: {rotation: 0.1, translation: 0.045, backward: 0.060, image: 0.1}
  image_error: mean_norm      # eq. (2) without the square: exponential convergence
  stop_error: 0.001           # normalised units, about 0.3 px of mean image error
simulation:
  duration: 150               # s
  seed: 0
robot:
  directives:
    - add_model:
        name: ur_like
        file: package://drake_vs_models/ur_like/ur_like.urdf   # the shipped UR5e-like arm
    # Its base 0.5 m below the scene (image +y is down), under the target 0.3 m ahead of
    # the desired camera, its +z up: R_WB = [[0, -1, 0], [0, 0, -1], [1, 0, 0]], 120 deg
    # about [1, -1, 1]. From there the wrist keeps away from its singularity along the
    # whole path (0.3 m to its left, it meets it, and the arm stops).
    - add_weld:
        parent: world
        child: ur_like::base
        X_PC:
          translation: [0.0, 0.5, 0.3]                    # m
          rotation: !AngleAxis {angle_deg: 120.0, axis: [1.0, -1.0, 1.0]}
  model_instance: ur_like
  camera_frame: ur_like::camera  # 0.05 m beyond the flange
  gravity: [0.0, 9.81, 0.0]   # m/s^2 in W: down is the image's +y
  # initial_joints absent: inverse kinematics places the camera at initial_camera.
  plant:                      # Drake's MultibodyPlantConfig
    time_step: 0.025          # s (the control period is a multiple)
    discrete_contact_approximation: sap
  joint_stiffness: 4000.0     # PD gains of the position-controlled joints
  joint_damping: 400.0
