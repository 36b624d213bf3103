# The seed paper's 2-link arm of section V in standard DH form (the same arm as
# specs/seed_2link.yaml, which uses the origin-axis form): l1 = 1, lc1 = 0.5, lc2 = 0.5 and,
# since the paper gives no length of link 2, a2 = 1. Frame i sits at the far end of link i,
# so a centre of mass lc_i from joint i lies at x = lc_i - a_i in frame i.
format: fjm-verify/spec/1
name: planar_2link_dh
constants:
  l1: 1.0
  a2: 1.0
  lc1: 0.5
  lc2: 0.5
robot:
  name: seed arm, DH form
  convention: dh
  gravity: [1.0, 0.0, 0.0]
  links:
    - joint:
        type: revolute
        dh: {a: 1.0, alpha: 0.0, d: 0.0}
        stiffness: {nominal: 0.5, min: 0.8, max: 1.2, variation: 1 + 0.2*sin(t), rate: 0.2, biased: true}
        rotor_inertia: {nominal: 0.25, min: 0.5, max: 0.5, biased: true}
      mass: {nominal: 1.0, min: 0.8, max: 1.2, variation: 1 + 0.2*sin(t), rate: 0.2}
      com: [-0.5, 0.0, 0.0]
      inertia: {xx: 0.0, yy: 1.0, zz: 1.0}
    - joint:
        type: revolute
        dh: {a: 1.0}
        stiffness: {nominal: 0.5, min: 0.8, max: 1.2, variation: 1 + 0.2*sin(t), rate: 0.2, biased: true}
        rotor_inertia: {nominal: 0.25, min: 0.5, max: 0.5, biased: true}
      mass: {nominal: 1.0, min: 0.8, max: 1.2, variation: 1 + 0.2*sin(t), rate: 0.2}
      com: [-0.5, 0.0, 0.0]
      inertia: {xx: 0.0, yy: 1.0, zz: 1.0}
controller:
  L11: [1.0, 1.0]
  L21: [2.0, 2.0]
  L12: [1.0, 1.0]
  L22: [2.0, 2.0]
  eps1: 150.0
  eps2: 150.0
  Q1: identity
  Q2: identity
  setpoint: [pi, 0.0]
  rho1:
    expression: 10*l1 + 3*(e1**2 + de1**2 + e2**2 + de2**2) + lc2*z1norm
  rho2: auto
  region:
    initial: {q_error: [0.5, 0.5]}
    operating: {z_radius: 10.0}
verification:
  seed: 1
  horizon: 20.0
