# Occlusions: 1 or 2 of 12 points hidden for 40 s, from 20 s into the run (wherever they
# are then), on the first 100 random starts of the global sweep, exact pixels. With more
# than 8 points left, the switching law estimates from the visible ones and goes on; it
# backs off only for a point that vanished from the bands, and for at most max_retreat.
base: example2_twelve_points.yaml
trials: 100
seed: 0
laws: [switching, pbvs, ibvs]
duration: 300
stop_error: 0.0002            # as in the global sweep
settle_time: 2.0
lost_points: [1, 2]
feature_loss: {start: 20.0, duration: 40.0}
start:
  max_angle_deg: 180
  distance: [0.5, 2.0]
  lateral: 0.1
