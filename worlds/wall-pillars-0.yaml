name: wall-pillars-0
description: 'AGRNav scene: a 1 m wall across x = 0 and ~70 low pillars'
family: wall-pillars
seed: 0
bounds: [-10.0, -10.0, 10.0, 10.0]
ground: road
start: [-8.0, 0.0]
goal: [8.0, 0.0]
objects:
  - {shape: box, class: building, center: [0.0, 0.0, 0.5], size: [0.2, 20.0, 1.0]}
  - {shape: box, class: pole, center: [-4.36, -8.7, 0.404], size: [1.05, 1.05, 0.807]}
  - {shape: box, class: pole, center: [7.79, 2.01, 0.564], size: [1.13, 1.13, 1.128]}
  - {shape: box, class: pole, center: [8.26, 6.0, 0.401], size: [1.02, 1.02, 0.801]}
  - {shape: box, class: pole, center: [-8.8, 4.33, 0.44], size: [1.14, 1.14, 0.879]}
  - {shape: box, class: pole, center: [0.78, -3.78, 0.495], size: [1.15, 1.15, 0.99]}
  - {shape: box, class: pole, center: [-7.21, 3.27, 0.546], size: [0.81, 0.81, 1.091]}
  - {shape: box, class: pole, center: [-2.2, 9.42, 0.621], size: [1.05, 1.05, 1.241]}
  - {shape: box, class: pole, center: [2.85, 3.57, 0.488], size: [1.07, 1.07, 0.975]}
  - {shape: box, class: pole, center: [4.24, 0.49, 0.47], size: [0.85, 0.85, 0.94]}
  - {shape: box, class: pole, center: [7.4, 8.25, 0.481], size: [0.99, 0.99, 0.961]}
  - {shape: box, class: pole, center: [-3.38, 1.79, 0.476], size: [1.03, 1.03, 0.952]}
  - {shape: box, class: pole, center: [7.43, -5.2, 0.54], size: [0.96, 0.96, 1.08]}
  - {shape: box, class: pole, center: [6.38, 5.5, 0.454], size: [0.83, 0.83, 0.908]}
  - {shape: box, class: pole, center: [-8.32, -3.09, 0.434], size: [1.15, 1.15, 0.868]}
  - {shape: box, class: pole, center: [5.64, -5.12, 0.412], size: [0.98, 0.98, 0.823]}
  - {shape: box, class: pole, center: [-5.74, -7.79, 0.531], size: [0.96, 0.96, 1.061]}
  - {shape: box, class: pole, center: [3.28, -5.73, 0.612], size: [0.92, 0.92, 1.224]}
  - {shape: box, class: pole, center: [-7.52, 2.46, 0.609], size: [0.95, 0.95, 1.217]}
  - {shape: box, class: pole, center: [2.29, 9.42, 0.614], size: [0.97, 0.97, 1.227]}
  - {shape: box, class: pole, center: [4.9, -0.05, 0.519], size: [0.98, 0.98, 1.038]}
  - {shape: box, class: pole, center: [-1.61, 4.43, 0.56], size: [1.11, 1.11, 1.12]}
  - {shape: box, class: pole, center: [-7.25, 4.31, 0.609], size: [1.17, 1.17, 1.217]}
  - {shape: box, class: pole, center: [-9.13, 6.84, 0.621], size: [1.19, 1.19, 1.242]}
  - {shape: box, class: pole, center: [-6.61, 8.89, 0.6], size: [1.18, 1.18, 1.2]}
  - {shape: box, class: pole, center: [-0.38, -5.05, 0.58], size: [1.13, 1.13, 1.161]}
  - {shape: box, class: pole, center: [-4.4, 0.73, 0.5], size: [1.17, 1.17, 0.999]}
  - {shape: box, class: pole, center: [-8.65, 4.37, 0.538], size: [1.17, 1.17, 1.076]}
  - {shape: box, class: pole, center: [4.21, -9.29, 0.571], size: [0.81, 0.81, 1.141]}
  - {shape: box, class: pole, center: [8.15, -8.24, 0.589], size: [1.01, 1.01, 1.179]}
  - {shape: box, class: pole, center: [-2.99, -1.34, 0.617], size: [0.83, 0.83, 1.235]}
  - {shape: box, class: pole, center: [-4.58, -4.9, 0.6], size: [1.02, 1.02, 1.2]}
  - {shape: box, class: pole, center: [-7.17, -4.04, 0.532], size: [0.89, 0.89, 1.064]}
  - {shape: box, class: pole, center: [5.88, 1.15, 0.465], size: [1.02, 1.02, 0.93]}
  - {shape: box, class: pole, center: [6.06, 2.41, 0.616], size: [0.97, 0.97, 1.232]}
  - {shape: box, class: pole, center: [1.0, 1.79, 0.591], size: [0.95, 0.95, 1.182]}
  - {shape: box, class: pole, center: [-1.79, 7.85, 0.41], size: [0.86, 0.86, 0.819]}
  - {shape: box, class: pole, center: [-1.6, 6.22, 0.402], size: [1.13, 1.13, 0.804]}
  - {shape: box, class: pole, center: [-8.03, 2.91, 0.462], size: [0.95, 0.95, 0.923]}
  - {shape: box, class: pole, center: [8.4, -7.06, 0.595], size: [1.08, 1.08, 1.189]}
  - {shape: box, class: pole, center: [-2.29, -1.35, 0.51], size: [0.82, 0.82, 1.02]}
  - {shape: box, class: pole, center: [5.19, -3.6, 0.461], size: [1.19, 1.19, 0.921]}
  - {shape: box, class: pole, center: [9.43, -3.51, 0.441], size: [0.94, 0.94, 0.882]}
  - {shape: box, class: pole, center: [5.89, 3.16, 0.616], size: [1.15, 1.15, 1.231]}
  - {shape: box, class: pole, center: [4.67, 6.79, 0.456], size: [1.17, 1.17, 0.911]}
  - {shape: box, class: pole, center: [3.26, 4.11, 0.438], size: [0.86, 0.86, 0.875]}
  - {shape: box, class: pole, center: [-5.8, 0.49, 0.518], size: [1.03, 1.03, 1.036]}
  - {shape: box, class: pole, center: [5.23, 9.18, 0.533], size: [0.8, 0.8, 1.065]}
  - {shape: box, class: pole, center: [-5.96, 3.29, 0.444], size: [0.93, 0.93, 0.888]}
  - {shape: box, class: pole, center: [1.94, 8.77, 0.416], size: [1.03, 1.03, 0.833]}
  - {shape: box, class: pole, center: [4.64, -6.13, 0.487], size: [1.0, 1.0, 0.975]}
  - {shape: box, class: pole, center: [4.33, -7.9, 0.489], size: [0.83, 0.83, 0.978]}
  - {shape: box, class: pole, center: [-0.52, 7.78, 0.572], size: [1.15, 1.15, 1.145]}
  - {shape: box, class: pole, center: [-7.02, -8.03, 0.416], size: [1.17, 1.17, 0.832]}
  - {shape: box, class: pole, center: [2.53, -0.06, 0.437], size: [1.15, 1.15, 0.874]}
  - {shape: box, class: pole, center: [-3.45, 3.99, 0.504], size: [1.07, 1.07, 1.007]}
  - {shape: box, class: pole, center: [5.5, -7.74, 0.53], size: [1.0, 1.0, 1.06]}
  - {shape: box, class: pole, center: [5.89, -0.21, 0.622], size: [0.88, 0.88, 1.245]}
  - {shape: box, class: pole, center: [8.86, 5.76, 0.508], size: [0.87, 0.87, 1.017]}
  - {shape: box, class: pole, center: [1.94, 2.93, 0.606], size: [1.13, 1.13, 1.211]}
  - {shape: box, class: pole, center: [6.42, -2.27, 0.473], size: [0.83, 0.83, 0.946]}
  - {shape: box, class: pole, center: [5.29, -0.27, 0.495], size: [1.2, 1.2, 0.99]}
  - {shape: box, class: pole, center: [-7.79, 3.93, 0.578], size: [1.15, 1.15, 1.155]}
  - {shape: box, class: pole, center: [-3.36, 5.6, 0.451], size: [1.12, 1.12, 0.901]}
  - {shape: box, class: pole, center: [-1.57, 0.79, 0.425], size: [0.94, 0.94, 0.851]}
  - {shape: box, class: pole, center: [-9.51, 4.65, 0.592], size: [0.96, 0.96, 1.183]}
  - {shape: box, class: pole, center: [3.9, 6.15, 0.621], size: [0.86, 0.86, 1.242]}
  - {shape: box, class: pole, center: [-1.43, 9.05, 0.619], size: [1.14, 1.14, 1.238]}
  - {shape: box, class: pole, center: [4.82, 7.86, 0.507], size: [1.0, 1.0, 1.014]}
  - {shape: box, class: pole, center: [3.8, -3.89, 0.573], size: [1.15, 1.15, 1.145]}
  - {shape: box, class: pole, center: [-7.71, -2.06, 0.417], size: [1.03, 1.03, 0.833]}
