# expect: robot.links: 33 links, more than the limit of 32
# problems: 1
# More links than limits.MAX_LINKS: refused before validation.
format: fjm-verify/spec/1
name: minimal_1link
robot:
  name: single flexible-joint pendulum
  convention: dh
  gravity: [0.0, -9.81, 0.0]
  links:
    - {joint: {type: revolute, dh: {a: 0.1}, stiffness: 50.0, rotor_inertia: 0.01}, mass: 1.0, com: [0, 0, 0], inertia: {xx: 0.01, yy: 0.01, zz: 0.01}}
    - {joint: {type: revolute, dh: {a: 0.1}, stiffness: 50.0, rotor_inertia: 0.01}, mass: 1.0, com: [0, 0, 0], inertia: {xx: 0.01, yy: 0.01, zz: 0.01}}
    - {joint: {type: revolute, dh: {a: 0.1}, stiffness: 50.0, rotor_inertia: 0.01}, mass: 1.0, com: [0, 0, 0], inertia: {xx: 0.01, yy: 0.01, zz: 0.01}}
    - {joint: {type: revolute, dh: {a: 0.1}, stiffness: 50.0, rotor_inertia: 0.01}, mass: 1.0, com: [0, 0, 0], inertia: {xx: 0.01, yy: 0.01, zz: 0.01}}
    - {joint: {type: revolute, dh: {a: 0.1}, stiffness: 50.0, rotor_inertia: 0.01}, mass: 1.0, com: [0, 0, 0], inertia: {xx: 0.01, yy: 0.01, zz: 0.01}}
    - {joint: {type: revolute, dh: {a: 0.1}, stiffness: 50.0, rotor_inertia: 0.01}, mass: 1.0, com: [0, 0, 0], inertia: {xx: 0.01, yy: 0.01, zz: 0.01}}
    - {joint: {type: revolute, dh: {a: 0.1}, stiffness: 50.0, rotor_inertia: 0.01}, mass: 1.0, com: [0, 0, 0], inertia: {xx: 0.01, yy: 0.01, zz: 0.01}}
    - {joint: {type: revolute, dh: {a: 0.1}, stiffness: 50.0, rotor_inertia: 0.01}, mass: 1.0, com: [0, 0, 0], inertia: {xx: 0.01, yy: 0.01, zz: 0.01}}
    - {joint: {type: revolute, dh: {a: 0.1}, stiffness: 50.0, rotor_inertia: 0.01}, mass: 1.0, com: [0, 0, 0], inertia: {xx: 0.01, yy: 0.01, zz: 0.01}}
    - {joint: {type: revolute, dh: {a: 0.1}, stiffness: 50.0, rotor_inertia: 0.01}, mass: 1.0, com: [0, 0, 0], inertia: {xx: 0.01, yy: 0.01, zz: 0.01}}
    - {joint: {type: revolute, dh: {a: 0.1}, stiffness: 50.0, rotor_inertia: 0.01}, mass: 1.0, com: [0, 0, 0], inertia: {xx: 0.01, yy: 0.01, zz: 0.01}}
    - {joint: {type: revolute, dh: {a: 0.1}, stiffness: 50.0, rotor_inertia: 0.01}, mass: 1.0, com: [0, 0, 0], inertia: {xx: 0.01, yy: 0.01, zz: 0.01}}
    - {joint: {type: revolute, dh: {a: 0.1}, stiffness: 50.0, rotor_inertia: 0.01}, mass: 1.0, com: [0, 0, 0], inertia: {xx: 0.01, yy: 0.01, zz: 0.01}}
    - {joint: {type: revolute, dh: {a: 0.1}, stiffness: 50.0, rotor_inertia: 0.01}, mass: 1.0, com: [0, 0, 0], inertia: {xx: 0.01, yy: 0.01, zz: 0.01}}
    - {joint: {type: revolute, dh: {a: 0.1}, stiffness: 50.0, rotor_inertia: 0.01}, mass: 1.0, com: [0, 0, 0], inertia: {xx: 0.01, yy: 0.01, zz: 0.01}}
    - {joint: {type: revolute, dh: {a: 0.1}, stiffness: 50.0, rotor_inertia: 0.01}, mass: 1.0, com: [0, 0, 0], inertia: {xx: 0.01, yy: 0.01, zz: 0.01}}
    - {joint: {type: revolute, dh: {a: 0.1}, stiffness: 50.0, rotor_inertia: 0.01}, mass: 1.0, com: [0, 0, 0], inertia: {xx: 0.01, yy: 0.01, zz: 0.01}}
    - {joint: {type: revolute, dh: {a: 0.1}, stiffness: 50.0, rotor_inertia: 0.01}, mass: 1.0, com: [0, 0, 0], inertia: {xx: 0.01, yy: 0.01, zz: 0.01}}
    - {joint: {type: revolute, dh: {a: 0.1}, stiffness: 50.0, rotor_inertia: 0.01}, mass: 1.0, com: [0, 0, 0], inertia: {xx: 0.01, yy: 0.01, zz: 0.01}}
    - {joint: {type: revolute, dh: {a: 0.1}, stiffness: 50.0, rotor_inertia: 0.01}, mass: 1.0, com: [0, 0, 0], inertia: {xx: 0.01, yy: 0.01, zz: 0.01}}
    - {joint: {type: revolute, dh: {a: 0.1}, stiffness: 50.0, rotor_inertia: 0.01}, mass: 1.0, com: [0, 0, 0], inertia: {xx: 0.01, yy: 0.01, zz: 0.01}}
    - {joint: {type: revolute, dh: {a: 0.1}, stiffness: 50.0, rotor_inertia: 0.01}, mass: 1.0, com: [0, 0, 0], inertia: {xx: 0.01, yy: 0.01, zz: 0.01}}
    - {joint: {type: revolute, dh: {a: 0.1}, stiffness: 50.0, rotor_inertia: 0.01}, mass: 1.0, com: [0, 0, 0], inertia: {xx: 0.01, yy: 0.01, zz: 0.01}}
    - {joint: {type: revolute, dh: {a: 0.1}, stiffness: 50.0, rotor_inertia: 0.01}, mass: 1.0, com: [0, 0, 0], inertia: {xx: 0.01, yy: 0.01, zz: 0.01}}
    - {joint: {type: revolute, dh: {a: 0.1}, stiffness: 50.0, rotor_inertia: 0.01}, mass: 1.0, com: [0, 0, 0], inertia: {xx: 0.01, yy: 0.01, zz: 0.01}}
    - {joint: {type: revolute, dh: {a: 0.1}, stiffness: 50.0, rotor_inertia: 0.01}, mass: 1.0, com: [0, 0, 0], inertia: {xx: 0.01, yy: 0.01, zz: 0.01}}
    - {joint: {type: revolute, dh: {a: 0.1}, stiffness: 50.0, rotor_inertia: 0.01}, mass: 1.0, com: [0, 0, 0], inertia: {xx: 0.01, yy: 0.01, zz: 0.01}}
    - {joint: {type: revolute, dh: {a: 0.1}, stiffness: 50.0, rotor_inertia: 0.01}, mass: 1.0, com: [0, 0, 0], inertia: {xx: 0.01, yy: 0.01, zz: 0.01}}
    - {joint: {type: revolute, dh: {a: 0.1}, stiffness: 50.0, rotor_inertia: 0.01}, mass: 1.0, com: [0, 0, 0], inertia: {xx: 0.01, yy: 0.01, zz: 0.01}}
    - {joint: {type: revolute, dh: {a: 0.1}, stiffness: 50.0, rotor_inertia: 0.01}, mass: 1.0, com: [0, 0, 0], inertia: {xx: 0.01, yy: 0.01, zz: 0.01}}
    - {joint: {type: revolute, dh: {a: 0.1}, stiffness: 50.0, rotor_inertia: 0.01}, mass: 1.0, com: [0, 0, 0], inertia: {xx: 0.01, yy: 0.01, zz: 0.01}}
    - {joint: {type: revolute, dh: {a: 0.1}, stiffness: 50.0, rotor_inertia: 0.01}, mass: 1.0, com: [0, 0, 0], inertia: {xx: 0.01, yy: 0.01, zz: 0.01}}
    - {joint: {type: revolute, dh: {a: 0.1}, stiffness: 50.0, rotor_inertia: 0.01}, mass: 1.0, com: [0, 0, 0], inertia: {xx: 0.01, yy: 0.01, zz: 0.01}}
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
  region:
    operating: {z_radius: 1.0}
