# The paper's Fig. 11 set-up: four Pumas enter from the bottom-left corner of
# a 4 km square and search it blind for one target, past one obstacle.
name: paper-fig11
origin: {lat: 55.8721, lon: -4.2882}      # geodetic origin of the local NED frame
altitude_m: 1228.65                       # the paper's trim altitude (4031 ft)
area: {north_m: [0, 4000], east_m: [0, 4000]}
swarm:
  size: 4
  entry: {north_m: -300, east_m: -300}    # bottom-left corner, outside the area
  spacing_m: 400
search:
  strategy: paper
  bits_per_axis: 4
  taboo_radius_m: 200
  acceptance_radius_m: 200
  pinpointers: 3
  time_limit_s: 3600
  seed: 1
world:
  targets:
    - {north_m: 2600, east_m: 2900, radius_m: 250}
  obstacles:
    - {north_m: 1500, east_m: 1200, radius_m: 30}
