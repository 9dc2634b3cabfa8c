# The schema example of issue 2: a 1 m wall across the whole map hides a tree behind it.
name: occluded-wall
description: a 1 m high wall across the map at x = 0 (fly over it); a tree stands behind it
bounds: [-10, -10, 10, 10]      # x_min, y_min, x_max, y_max in metres; ground plane at z = 0
ground: road                     # class of the ground plane (default road)
start: [-8.0, 0.0]               # start on the ground (x, y)
goal: [8.0, 0.0]                 # goal on the ground (x, y)
objects:
  - {shape: box, class: building, center: [0, 0, 0.5], size: [0.2, 20, 1.0], yaw: 0.0}
  - {shape: cylinder, class: trunk, center: [3, 2, 1.0], radius: 0.2, height: 2.0}
  - {shape: sphere, class: vegetation, center: [3, 2, 2.5], radius: 1.0}
