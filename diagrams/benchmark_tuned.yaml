# Each law's speed, chosen by drake-vs-benchmark --tune (drake_vs.tuning states the rule).
# Made by `drake-vs-benchmark benchmark --tune --out results/tuning`.
laws:
  cbf:
    speed: fastest
    gain_scale: 1.0
  cbf_ibvs:
    speed: fastest
    gain_scale: 1.0
  ibvs:
    speed: fastest
    gain_scale: 1.0
  partitioned:
    speed: fastest
    gain_scale: 1.0
  pbvs:
    speed: fastest
    gain_scale: 1.0
  switching:
    speed: fastest
    gain_scale: 1.0
  two_half_d:
    speed: fastest
    gain_scale: 1.0
  vpc:
    speed: paper
    gain_scale: 1.0
