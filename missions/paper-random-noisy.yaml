# missions/paper-random.yaml with a primary sensor that errs: fitness noise of
# 0.05 (standard deviation), one positive reading in ten missed, and a false
# alarm every 500 s per vehicle. What the README's realistic-sensing campaign is
# measured on. 1800 s per run, not 600: at 600 s one run in twenty (seed 4, the
# target on the far edge) has not yet found its target, with an exact sensor as
# with this one; the whole area is searched by about 1250 s (seed 4: target
# pinpointed at 822 s, area complete at 1237 s), so by 1800 s every target is.
name: paper-random-noisy
origin: {lat: 55.8721, lon: -4.2882}
altitude_m: 1228.65
area: {north_m: [0, 4000], east_m: [0, 4000]}
swarm:
  size: 4
  entry: {north_m: -300, east_m: -300}
  spacing_m: 400
search:
  strategy: paper
  bits_per_axis: 4
  taboo_radius_m: 200
  acceptance_radius_m: 200
  pinpointers: 3
  time_limit_s: 1800
  seed: 1
world:
  random_targets: {count: 1, radius_m: 250}
  sensor: {fitness_noise_sd: 0.05, detection_probability: 0.9, false_alarm_rate_per_s: 0.002}
  obstacles:
    - {north_m: 1500, east_m: 1200, radius_m: 30}
