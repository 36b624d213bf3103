# expect: controller.rho1.expression: rho1 must be continuously differentiable
# expect: abs(de1): a kink where de1 = 0
# problems: 1
# A kink where alpha1 != 0 makes du1/dt jump (found by a hostile test: CERTIFIED with --no-simulate).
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
  Q2: [1.0, 2.0]
  setpoint: [0.0]
  rho1: {expression: "1.3 + 0.25*z1norm + 3*abs(de1)"}
  region:
    operating: {z_radius: 1.0}
