name: corridor-0
description: maze of tall walls with dead ends hidden behind corners and a few low walls
family: corridor
seed: 0
bounds: [-12.0, -12.0, 12.0, 12.0]
ground: road
start: [-10.0, 2.0]
goal: [10.0, -2.0]
objects:
  - {shape: box, class: building, center: [-8.0, -2.0, 1.711], size: [0.3, 4.3, 3.423]}
  - {shape: box, class: building, center: [-4.0, -2.0, 1.525], size: [0.3, 4.3, 3.05]}
  - {shape: box, class: building, center: [-4.0, 2.0, 1.513], size: [0.3, 4.3, 3.025]}
  - {shape: box, class: building, center: [-4.0, 6.0, 1.518], size: [0.3, 4.3, 3.037]}
  - {shape: box, class: building, center: [0.0, -6.0, 1.712], size: [0.3, 4.3, 3.423]}
  - {shape: box, class: building, center: [0.0, 6.0, 1.618], size: [0.3, 4.3, 3.236]}
  - {shape: box, class: fence, center: [0.0, 10.0, 0.65], size: [0.3, 4.3, 1.3]}
  - {shape: box, class: building, center: [4.0, 2.0, 1.484], size: [0.3, 4.3, 2.968]}
  - {shape: box, class: building, center: [4.0, 6.0, 1.42], size: [0.3, 4.3, 2.841]}
  - {shape: box, class: building, center: [8.0, 6.0, 1.453], size: [0.3, 4.3, 2.905]}
  - {shape: box, class: building, center: [8.0, 10.0, 1.679], size: [0.3, 4.3, 3.357]}
  - {shape: box, class: building, center: [-10.0, 4.0, 1.418], size: [4.3, 0.3, 2.836]}
  - {shape: box, class: building, center: [-6.0, -8.0, 1.469], size: [4.3, 0.3, 2.939]}
  - {shape: box, class: fence, center: [-6.0, 8.0, 0.574], size: [4.3, 0.3, 1.148]}
  - {shape: box, class: building, center: [-2.0, -8.0, 1.635], size: [4.3, 0.3, 3.27]}
  - {shape: box, class: building, center: [-2.0, 0.0, 1.73], size: [4.3, 0.3, 3.459]}
  - {shape: box, class: building, center: [2.0, -8.0, 1.437], size: [4.3, 0.3, 2.874]}
  - {shape: box, class: building, center: [2.0, 0.0, 1.725], size: [4.3, 0.3, 3.449]}
  - {shape: box, class: building, center: [6.0, -8.0, 1.734], size: [4.3, 0.3, 3.468]}
  - {shape: box, class: building, center: [6.0, -4.0, 1.549], size: [4.3, 0.3, 3.098]}
  - {shape: box, class: building, center: [6.0, 0.0, 1.748], size: [4.3, 0.3, 3.497]}
  - {shape: box, class: building, center: [10.0, -4.0, 1.561], size: [4.3, 0.3, 3.122]}
  - {shape: box, class: building, center: [-11.85, 0.0, 1.75], size: [0.3, 24.0, 3.5]}
  - {shape: box, class: building, center: [0.0, -11.85, 1.75], size: [24.0, 0.3, 3.5]}
  - {shape: box, class: building, center: [11.85, 0.0, 1.75], size: [0.3, 24.0, 3.5]}
  - {shape: box, class: building, center: [0.0, 11.85, 1.75], size: [24.0, 0.3, 3.5]}
  - {shape: box, class: other-vehicle, center: [6.46, -2.14, 0.617], size: [0.76, 0.76, 1.234]}
  - {shape: box, class: other-vehicle, center: [-2.62, 6.37, 0.714], size: [0.97, 0.97, 1.427]}
  - {shape: box, class: other-vehicle, center: [6.58, 6.77, 0.729], size: [0.51, 0.51, 1.457]}
  - {shape: box, class: other-vehicle, center: [-9.32, -6.37, 0.519], size: [0.9, 0.9, 1.039]}
  - {shape: box, class: other-vehicle, center: [-6.74, 2.37, 0.557], size: [0.97, 0.97, 1.114]}
