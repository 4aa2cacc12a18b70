# Generalisation check for the adaptive search (not tuned on): three Pumas
# enter a 3 km square from beyond its east side, one target drawn per seed.
name: square-3k-east-3
origin: {lat: 55.8721, lon: -4.2882}
altitude_m: 1228.65
area: {north_m: [0, 3000], east_m: [0, 3000]}
swarm:
  size: 3
  entry: {north_m: 1100, east_m: 3300}
  spacing_m: 400
search:
  strategy: adaptive
  bits_per_axis: 4
  taboo_radius_m: 200
  acceptance_radius_m: 200
  pinpointers: 2
  time_limit_s: 600
  seed: 1
world:
  random_targets: {count: 1, radius_m: 250}
  obstacles: []
