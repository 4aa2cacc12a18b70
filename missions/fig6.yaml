# The paper's Fig. 6: one Puma flies a course of waypoints with an obstacle
# placed directly between two of them. `simfleet fly missions/fig6.yaml --out
# DIR --compare-without-avoidance` draws the path with avoidance (solid) and
# without it (dashed), the waypoints' 200 m acceptance circles and the
# obstacle's 300 m detection circle.
name: paper-fig6
origin: {lat: 55.8721, lon: -4.2882}
altitude_m: 1228.65
area: {north_m: [0, 4000], east_m: [0, 4000]}
swarm:
  size: 1
  entry: {north_m: -500, east_m: 0}
search:
  acceptance_radius_m: 200
  time_limit_s: 600
  seed: 1
world:
  targets: []
  obstacles:
    - {north_m: 1500, east_m: 0, radius_m: 50}   # directly between waypoints 1 and 2
waypoints:
  1:
    - {north_m: 0, east_m: 0}
    - {north_m: 3000, east_m: 0}
    - {north_m: 3000, east_m: 2500}
    - {north_m: 500, east_m: 2500}
