# expect: controller.Q2: expected diagonal entries whose smallest is above 1e-10 times the largest
# problems: 1
# A weighting matrix so ill-conditioned that nothing computed from it is precise.
format: fjm-verify/spec/1
name: minimal_1link
robot:
  name: single flexible-joint pendulum
  convention: dh
  gravity: [0.0, -9.81, 0.0]
  links:
    - joint:
        type: revolute
        dh: {a: 0.5}
        stiffness: 50.0           # N m/rad
        rotor_inertia: 0.01       # kg m^2, link side
      mass: 1.0
      com: [-0.25, 0.0, 0.0]      # frame 1 sits at the tip: the centre is 0.25 m behind it
      inertia: {xx: 0.0, yy: 0.02, zz: 0.02}
controller:
  L11: [1.0]
  L21: [2.0]
  L12: [1.0]
  L22: [2.0]
  eps1: 0.1
  eps2: 0.1
  Q1: identity
  Q2: [1e-9, 1e5]
  setpoint: [0.0]
  region:
    operating: {z_radius: 1.0}
