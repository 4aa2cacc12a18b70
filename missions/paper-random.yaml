# The paper's Fig. 11 set-up with its one target drawn uniformly inside the
# area from each run's seed: what the search-effectiveness table of the README
# and bench/RESULTS.md is measured on (gcs campaign, 600 s per run, enough to
# detect and pinpoint but rarely to search the whole area).
name: paper-random-target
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
  time_limit_s: 600
  seed: 1
world:
  random_targets: {count: 1, radius_m: 250}
  obstacles:
    - {north_m: 1500, east_m: 1200, radius_m: 30}
