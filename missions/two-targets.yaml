# Two targets far apart and one obstacle: the swarm must pinpoint one while a
# searcher keeps looking, then put the second on the to-do list and take it.
name: two-targets
origin: {lat: 55.8721, lon: -4.2882}
altitude_m: 1228.65
area: {north_m: [0, 4000], east_m: [0, 4000]}
swarm:
  size: 4
  entry: {north_m: -300, east_m: -300}
  spacing_m: 400
search:
  strategy: paper
  time_limit_s: 3600
  seed: 2
world:
  targets:
    - {north_m: 3000, east_m: 900, radius_m: 250}
    - {north_m: 1000, east_m: 3100, radius_m: 250}
  obstacles:
    - {north_m: 2000, east_m: 2000, radius_m: 30}
