# expect: robot.links[0].mass.variation: unknown name 'x': a variation may use t and the names under 'constants'
# expect: controller.setpoint[1]: unknown name 't'
# expect: controller.rho1.expression: unknown name 's1': rho1 may use e1..e2, de1..de2, z1norm and the names under 'constants'
# expect: controller.rho2.expression: unknown name 'e3': rho2 may use
# problems: 4
# Names an expression may not use: x in a variation, e3 for a 2-joint arm, s1
# in rho1 (it bounds h1, a function of z1 only), t in a setpoint.
format: fjm-verify/spec/1
name: invalid_case
constants:
  lc: 0.5
robot:
  name: planar 2-link test arm
  convention: origin-axis
  gravity: [0.0, -9.81, 0.0]
  links:
    - joint:
        type: revolute
        axis: [0, 0, 1]
        stiffness: {nominal: 100.0, min: 90.0, max: 110.0}
        rotor_inertia: 0.05
      mass: {nominal: 1.0, min: 0.8, max: 1.2, variation: 1 + 0.2*sin(x*t), rate: 0.2}
      com: [0.5, 0.0, 0.0]
      inertia: {xx: 0.001, yy: 0.02, zz: 0.02}
    - joint:
        type: revolute
        origin: {xyz: [1.0, 0.0, 0.0]}
        axis: [0, 0, 1]
        stiffness: 100.0
        rotor_inertia: 0.05
      mass: 1.0
      com: [0.5, 0.0, 0.0]
      inertia: {xx: 0.001, yy: 0.02, zz: 0.02}
controller:
  L11: [1.0, 1.0]
  L21: [2.0, 2.0]
  L12: [1.0, 1.0]
  L22: [2.0, 2.0]
  eps1: 0.1
  eps2: 0.1
  Q1: identity
  Q2: identity
  setpoint: [pi/2, t]
  rho1: {expression: 1 + e1**2 + s1**2}
  rho2: {expression: 1 + e3**2 + ds2**2}
  region:
    initial: {q_error: [0.1, 0.1]}
    operating: {z_radius: 1.0}
verification:
  seed: 0
  horizon: 10.0
