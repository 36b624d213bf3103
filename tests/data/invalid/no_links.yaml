# expect: robot.links: expected at least 1 item(s), got 0
# problems: 1
# A robot needs at least one link.
format: fjm-verify/spec/1
name: invalid_case
constants:
  lc: 0.5
robot:
  name: planar 2-link test arm
  convention: origin-axis
  gravity: [0.0, -9.81, 0.0]
  links: []
controller:
  L11: [1.0, 1.0]
  L21: [2.0, 2.0]
  L12: [1.0, 1.0]
  L22: [2.0, 2.0]
  eps1: 0.1
  eps2: 0.1
  Q1: identity
  Q2: identity
  setpoint: [pi/2, 0.0]
  rho1: auto
  rho2: auto
  region:
    initial: {q_error: [0.1, 0.1]}
    operating: {z_radius: 1.0}
verification:
  seed: 0
  horizon: 10.0
