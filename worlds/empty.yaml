# Flat road and nothing else: for tests and sanity checks.
name: empty
description: no obstacles
bounds: [-10, -10, 10, 10]
ground: road
start: [-8.0, 0.0]
goal: [8.0, 0.0]
objects: []
