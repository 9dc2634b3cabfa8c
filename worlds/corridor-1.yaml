name: corridor-1
description: maze of tall walls with dead ends hidden behind corners and a few low walls
family: corridor
seed: 1
bounds: [-12.0, -12.0, 12.0, 12.0]
ground: road
start: [-10.0, 2.0]
goal: [10.0, 2.0]
objects:
  - {shape: box, class: building, center: [-8.0, -6.0, 1.414], size: [0.3, 4.3, 2.828]}
  - {shape: box, class: building, center: [-8.0, 2.0, 1.561], size: [0.3, 4.3, 3.122]}
  - {shape: box, class: fence, center: [-8.0, 6.0, 0.592], size: [0.3, 4.3, 1.185]}
  - {shape: box, class: building, center: [-4.0, 6.0, 1.608], size: [0.3, 4.3, 3.215]}
  - {shape: box, class: building, center: [-4.0, 10.0, 1.694], size: [0.3, 4.3, 3.388]}
  - {shape: box, class: building, center: [0.0, -6.0, 1.579], size: [0.3, 4.3, 3.158]}
  - {shape: box, class: building, center: [0.0, -2.0, 1.452], size: [0.3, 4.3, 2.904]}
  - {shape: box, class: building, center: [4.0, -2.0, 1.639], size: [0.3, 4.3, 3.278]}
  - {shape: box, class: building, center: [4.0, 2.0, 1.467], size: [0.3, 4.3, 2.934]}
  - {shape: box, class: building, center: [8.0, 2.0, 1.467], size: [0.3, 4.3, 2.934]}
  - {shape: box, class: fence, center: [8.0, 6.0, 0.657], size: [0.3, 4.3, 1.313]}
  - {shape: box, class: building, center: [-10.0, 0.0, 1.707], size: [4.3, 0.3, 3.414]}
  - {shape: box, class: building, center: [-6.0, -8.0, 1.496], size: [4.3, 0.3, 2.992]}
  - {shape: box, class: fence, center: [-6.0, -4.0, 0.594], size: [4.3, 0.3, 1.187]}
  - {shape: box, class: building, center: [-6.0, 0.0, 1.692], size: [4.3, 0.3, 3.385]}
  - {shape: box, class: building, center: [-2.0, -8.0, 1.475], size: [4.3, 0.3, 2.951]}
  - {shape: box, class: building, center: [-2.0, 0.0, 1.682], size: [4.3, 0.3, 3.364]}
  - {shape: box, class: building, center: [-2.0, 4.0, 1.453], size: [4.3, 0.3, 2.905]}
  - {shape: box, class: building, center: [2.0, -8.0, 1.713], size: [4.3, 0.3, 3.426]}
  - {shape: box, class: building, center: [2.0, 4.0, 1.606], size: [4.3, 0.3, 3.213]}
  - {shape: box, class: fence, center: [2.0, 8.0, 0.602], size: [4.3, 0.3, 1.204]}
  - {shape: box, class: building, center: [6.0, -8.0, 1.689], size: [4.3, 0.3, 3.379]}
  - {shape: box, class: building, center: [6.0, -4.0, 1.631], size: [4.3, 0.3, 3.262]}
  - {shape: box, class: building, center: [6.0, 8.0, 1.669], size: [4.3, 0.3, 3.338]}
  - {shape: box, class: building, center: [10.0, 0.0, 1.691], size: [4.3, 0.3, 3.382]}
  - {shape: box, class: building, center: [-11.85, 0.0, 1.75], size: [0.3, 24.0, 3.5]}
  - {shape: box, class: building, center: [0.0, -11.85, 1.75], size: [24.0, 0.3, 3.5]}
  - {shape: box, class: building, center: [11.85, 0.0, 1.75], size: [0.3, 24.0, 3.5]}
  - {shape: box, class: building, center: [0.0, 11.85, 1.75], size: [24.0, 0.3, 3.5]}
  - {shape: box, class: other-vehicle, center: [-6.54, -10.2, 0.408], size: [0.91, 0.91, 0.817]}
  - {shape: box, class: other-vehicle, center: [-10.17, 5.21, 0.381], size: [0.59, 0.59, 0.762]}
  - {shape: box, class: other-vehicle, center: [2.21, -2.19, 0.613], size: [0.55, 0.55, 1.225]}
