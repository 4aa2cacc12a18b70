# A harder field: three targets, four obstacles, one of them a flock of birds
# crossing the area at 5 m/s, which the sensors cannot tell from a mast.
name: cluttered
origin: {lat: 55.8721, lon: -4.2882}
altitude_m: 1228.65
area: {north_m: [0, 5000], east_m: [0, 5000]}
swarm:
  size: 4
  entry: {north_m: -300, east_m: -300}
  spacing_m: 400
search:
  strategy: paper
  time_limit_s: 5400
  seed: 3
world:
  targets:
    - {north_m: 4200, east_m: 1000, radius_m: 250}
    - {north_m: 2500, east_m: 3800, radius_m: 250}
    - {north_m: 800, east_m: 2200, radius_m: 250}
  obstacles:
    - {north_m: 1500, east_m: 1200, radius_m: 30}
    - {north_m: 3300, east_m: 2600, radius_m: 40}
    - {north_m: 2200, east_m: 4400, radius_m: 25}
    - {north_m: 800, east_m: 4500, radius_m: 60, velocity_mps: {north: 0, east: -5}}
