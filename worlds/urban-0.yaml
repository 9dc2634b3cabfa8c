name: urban-0
description: street with sidewalks, buildings, a side street, parked and stopped vehicles
family: urban
seed: 0
bounds: [-12.0, -12.0, 12.0, 12.0]
ground: road
start: [-10.0, -0.92]
goal: [10.0, -0.97]
objects:
  - {shape: box, class: sidewalk, center: [0.0, -4.36, 0.025], size: [24.0, 1.77, 0.05]}
  - {shape: box, class: sidewalk, center: [0.0, 4.36, 0.025], size: [24.0, 1.77, 0.05]}
  - {shape: box, class: building, center: [-9.04, -7.77, 5.74], size: [5.92, 5.04, 11.481]}
  - {shape: box, class: building, center: [-3.35, -8.36, 2.134], size: [3.01, 6.22, 4.269]}
  - {shape: box, class: building, center: [1.1, -8.37, 4.166], size: [3.7, 6.24, 8.332]}
  - {shape: box, class: building, center: [5.74, -6.8, 2.497], size: [4.69, 3.11, 4.994]}
  - {shape: box, class: building, center: [10.55, -7.9, 3.535], size: [2.9, 5.31, 7.069]}
  - {shape: box, class: building, center: [-8.54, 8.03, 4.602], size: [6.92, 5.57, 9.204]}
  - {shape: box, class: building, center: [-2.54, 8.62, 2.54], size: [3.01, 6.75, 5.081]}
  - {shape: box, class: building, center: [7.74, 7.73, 3.241], size: [5.89, 4.97, 6.482]}
  - {shape: box, class: other-vehicle, center: [2.66, 9.08, 0.75], size: [1.8, 4.2, 1.5], yaw: -0.057}
  - {shape: cylinder, class: person, center: [2.09, 10.55, 0.875], radius: 0.3, height: 1.75}
  - {shape: box, class: car, center: [1.5, -2.38, 0.745], size: [3.92, 1.8, 1.49], yaw: -0.027}
  - {shape: box, class: car, center: [6.02, -2.38, 0.709], size: [3.96, 1.8, 1.418], yaw: -0.02}
  - {shape: box, class: car, center: [-9.36, 2.38, 0.711], size: [4.09, 1.8, 1.421], yaw: 0.043}
  - {shape: box, class: car, center: [-4.05, 2.38, 0.743], size: [4.2, 1.8, 1.485], yaw: 0.05}
  - {shape: box, class: car, center: [2.18, 2.38, 0.75], size: [4.41, 1.8, 1.499], yaw: 0.029}
  - {shape: box, class: car, center: [7.69, 2.38, 0.793], size: [4.37, 1.8, 1.586], yaw: 0.023}
  - {shape: cylinder, class: person, center: [-2.25, 0.34, 0.875], radius: 0.3, height: 1.75}
  - {shape: cylinder, class: bicyclist, center: [6.66, 0.01, 0.875], radius: 0.3, height: 1.75}
  - {shape: cylinder, class: person, center: [3.79, -0.24, 0.875], radius: 0.3, height: 1.75}
  - {shape: cylinder, class: pole, center: [-9.42, -3.88, 2.778], radius: 0.08, height: 5.555}
  - {shape: box, class: traffic-sign, center: [-9.42, -3.88, 2.55], size: [0.05, 0.7, 0.7]}
  - {shape: cylinder, class: pole, center: [-3.74, -3.88, 2.577], radius: 0.08, height: 5.154}
  - {shape: cylinder, class: pole, center: [1.94, -3.88, 2.672], radius: 0.08, height: 5.344}
  - {shape: cylinder, class: pole, center: [7.62, -3.88, 2.11], radius: 0.08, height: 4.22}
  - {shape: cylinder, class: pole, center: [-9.76, 3.88, 2.694], radius: 0.08, height: 5.388}
  - {shape: cylinder, class: pole, center: [-2.92, 3.88, 2.733], radius: 0.08, height: 5.466}
  - {shape: cylinder, class: pole, center: [3.93, 3.88, 2.463], radius: 0.08, height: 4.926}
  - {shape: box, class: traffic-sign, center: [3.93, 3.88, 2.55], size: [0.05, 0.7, 0.7]}
  - {shape: cylinder, class: pole, center: [10.77, 3.88, 2.229], radius: 0.08, height: 4.458}
  - {shape: box, class: fence, center: [2.85, -5.1, 0.549], size: [5.0, 0.1, 1.098]}
