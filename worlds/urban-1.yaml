name: urban-1
description: street with sidewalks, buildings, a side street, parked and stopped vehicles
family: urban
seed: 1
bounds: [-12.0, -12.0, 12.0, 12.0]
ground: road
start: [-10.0, -0.71]
goal: [10.0, 0.9]
objects:
  - {shape: box, class: sidewalk, center: [0.0, -4.61, 0.025], size: [24.0, 2.45, 0.05]}
  - {shape: box, class: sidewalk, center: [0.0, 4.61, 0.025], size: [24.0, 2.45, 0.05]}
  - {shape: box, class: building, center: [-9.68, -8.2, 2.11], size: [4.64, 4.74, 4.22]}
  - {shape: box, class: building, center: [-4.89, -8.92, 3.319], size: [2.68, 6.17, 6.638]}
  - {shape: box, class: building, center: [4.37, -7.81, 3.814], size: [6.15, 3.96, 7.628]}
  - {shape: box, class: building, center: [9.82, -7.66, 3.049], size: [4.35, 3.64, 6.099]}
  - {shape: box, class: building, center: [-9.94, 8.1, 5.923], size: [4.12, 4.54, 11.846]}
  - {shape: box, class: building, center: [-3.49, 8.19, 3.108], size: [5.9, 4.71, 6.215]}
  - {shape: box, class: building, center: [3.14, 8.15, 2.463], size: [6.88, 4.63, 4.927]}
  - {shape: box, class: building, center: [9.76, 8.3, 5.669], size: [4.48, 4.94, 11.338]}
  - {shape: box, class: other-vehicle, center: [-1.07, -8.48, 0.75], size: [1.8, 4.2, 1.5], yaw: -0.175}
  - {shape: cylinder, class: person, center: [-0.71, -12.47, 0.875], radius: 0.3, height: 1.75}
  - {shape: box, class: car, center: [-2.85, -2.28, 0.779], size: [4.35, 1.8, 1.557], yaw: 0.03}
  - {shape: box, class: truck, center: [-7.53, 1.93, 1.652], size: [7.29, 2.5, 3.304], yaw: -0.022}
  - {shape: box, class: car, center: [-0.84, 2.28, 0.796], size: [4.44, 1.8, 1.593], yaw: -0.002}
  - {shape: box, class: car, center: [5.36, 2.28, 0.702], size: [4.27, 1.8, 1.405], yaw: 0.042}
  - {shape: cylinder, class: bicyclist, center: [2.58, -0.96, 0.875], radius: 0.3, height: 1.75}
  - {shape: box, class: fence, center: [0.83, -1.32, 0.509], size: [0.15, 3.1, 1.018]}
  - {shape: cylinder, class: bicyclist, center: [5.01, -1.41, 0.875], radius: 0.3, height: 1.75}
  - {shape: cylinder, class: pole, center: [-10.44, -3.78, 2.232], radius: 0.08, height: 4.464}
  - {shape: cylinder, class: pole, center: [-4.26, -3.78, 2.39], radius: 0.08, height: 4.78}
  - {shape: cylinder, class: pole, center: [1.92, -3.78, 2.625], radius: 0.08, height: 5.251}
  - {shape: cylinder, class: pole, center: [8.1, -3.78, 2.522], radius: 0.08, height: 5.043}
  - {shape: box, class: traffic-sign, center: [8.1, -3.78, 2.55], size: [0.05, 0.7, 0.7]}
  - {shape: cylinder, class: pole, center: [-9.81, 3.78, 2.201], radius: 0.08, height: 4.402}
  - {shape: cylinder, class: pole, center: [-1.99, 3.78, 2.758], radius: 0.08, height: 5.517}
  - {shape: box, class: traffic-sign, center: [-1.99, 3.78, 2.55], size: [0.05, 0.7, 0.7]}
  - {shape: cylinder, class: pole, center: [5.83, 3.78, 2.642], radius: 0.08, height: 5.283}
  - {shape: box, class: traffic-sign, center: [5.83, 3.78, 2.55], size: [0.05, 0.7, 0.7]}
  - {shape: box, class: fence, center: [-0.92, 5.68, 0.626], size: [5.0, 0.1, 1.252]}
