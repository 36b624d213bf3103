# A revolute-prismatic arm in the origin-axis form, exercising the less common parts of the
# format: a prismatic joint with its range, rpy, an axis given with a non-unit length, an
# uncertain product of inertia, a rate bound without a variation, YAML 1.2 floats (1e-3),
# an anchor/alias, full P matrices instead of Q, norm-polynomial bounding functions and
# every verification field.
format: fjm-verify/spec/1
name: rp_arm.test-1
description: test arm, not a real robot
constants:
  stroke: 0.4
  half: stroke/2
robot:
  name: RP test arm
  convention: origin-axis
  gravity: [0.0, 0.0, -9.81]
  links:
    - name: turret
      joint:
        type: revolute
        origin: {xyz: [0.0, 0.0, 0.3], rpy: [0.0, 0.0, 0.0]}
        axis: [0.0, 0.0, 2.0]
        stiffness: &k {nominal: 200.0, min: 180.0, max: 220.0, rate: 5.0}
        rotor_inertia: 2e-2
        range: [-3.0, 3.0]
      mass: 4.0
      com: [0.0, 0.0, 0.1]
      inertia: {xx: 0.02, yy: 0.02, zz: 0.01, xy: {nominal: 0.0, min: -1e-3, max: 1e-3}}
    - name: slide
      joint:
        type: prismatic
        origin: {xyz: [0.1, 0.0, 0.2], rpy: [-1.5707963267948966, 0.0, 0.0]}
        axis: [0.0, 0.0, 1.0]
        stiffness: *k
        rotor_inertia: 0.5        # kg: a prismatic drive's rotor, reflected to the link
        range: [0.0, 0.4]
      mass: {nominal: 1.5, min: 1.0, max: 2.0}
      com: [0.0, 0.0, -0.1]
      inertia: {xx: 0.01, yy: 0.01, zz: 1.0E-3}
controller:
  structure: computed-torque+robust
  link_acceleration: nominal-model
  L11: [4.0, 4.0]
  L21: [4.0, 4.0]
  L12: [9.0, 9.0]
  L22: [6.0, 6.0]
  eps1: 1e-2
  eps2: 1e-2
  P1: [[2.0, 0.0, 0.1, 0.0], [0.0, 2.0, 0.0, 0.1], [0.1, 0.0, 1.0, 0.0], [0.0, 0.1, 0.0, 1.0]]
  P2: [[1.2, 0.0, 0.05, 0.0], [0.0, 1.2, 0.0, 0.05], [0.05, 0.0, 0.1, 0.0], [0.0, 0.05, 0.0, 0.1]]
  setpoint: [pi/4, half]
  rho1: {norm_polynomial: [1.0, 0.5, 0.1]}
  rho2:
    expression: 2 + znorm**2 + abs(s1) + abs(ds2) + sqrt(e1**2 + de1**2) + z1norm*z2norm
  region:
    initial:
      q_error: [0.1, 0.05]
      dq: [0.0, 0.0]
      deflection: [0.01, 0.0]
      dtheta: [0.0, 0.0]
    operating: {z_radius: 2.0}
verification:
  seed: 7
  horizon: 5.0
  samples: {constants: 1000, optimizer_starts: 2, bounding: 1000, scenarios: 8}
