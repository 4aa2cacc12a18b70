# Generalisation check for the adaptive search (not tuned on): a 6 km x 2 km
# strip entered from the middle of its long south side, four Pumas, one target
# drawn uniformly per seed.
name: strip-6x2-side
origin: {lat: 55.8721, lon: -4.2882}
altitude_m: 1228.65
area: {north_m: [0, 2000], east_m: [0, 6000]}
swarm:
  size: 4
  entry: {north_m: -300, east_m: 2400}
  spacing_m: 400
search:
  strategy: adaptive
  bits_per_axis: 4
  taboo_radius_m: 200
  acceptance_radius_m: 200
  pinpointers: 3
  time_limit_s: 600
  seed: 1
world:
  random_targets: {count: 1, radius_m: 250}
  obstacles: []
