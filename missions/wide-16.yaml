# Sixteen Pumas enter an 8 km square from its bottom-left corner and search it
# for three targets drawn uniformly inside it from each run's seed, with the
# adaptive search (T* = A / (N W v) = 95 s, as for the paper's four in 4 km).
name: wide-16
origin: {lat: 55.8721, lon: -4.2882}
altitude_m: 1228.65
area: {north_m: [0, 8000], east_m: [0, 8000]}
swarm:
  size: 16
  entry: {north_m: -300, east_m: -300}
  spacing_m: 400
search:
  strategy: adaptive
  bits_per_axis: 5
  taboo_radius_m: 200
  acceptance_radius_m: 200
  pinpointers: 3
  time_limit_s: 900
  seed: 1
world:
  random_targets: {count: 3, radius_m: 250}
  obstacles:
    - {north_m: 3000, east_m: 2400, radius_m: 30}
    - {north_m: 5500, east_m: 6000, radius_m: 30}
