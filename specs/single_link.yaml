# Single-link arm with one elastic revolute joint: the classic example of Spong's model
# (M. W. Spong, "Modeling and control of elastic joint robots", ASME J. Dyn. Sys. Meas.
# Control 109, 1987), in its usual single-link form
#
#     I q'' + m g lc sin(q) + K (q - theta) = 0,      J theta'' + K (theta - q) = u,
#
# with I = m lc^2 + Izz the link inertia about the joint axis.
#
# THE NUMBERS ARE ILLUSTRATIVE, not taken from a particular paper or machine: a uniform
# slender rod of length 1 m and mass 1 kg (lc = 0.5 m, Izz = m L^2 / 12 about its centre of
# mass), a spring of 100 N m/rad and a reflected rotor inertia of 0.5 kg m^2. The mass
# (+-10 %, e.g. an unknown payload) and the stiffness (+-20 %) are uncertain.
format: fjm-verify/spec/1
name: single_link
description: >
  Single-link elastic-joint arm in a vertical plane (Spong's model, illustrative numbers):
  1 m, 1 kg slender link, K = 100 N m/rad +-20 %, J = 0.5 kg m^2, mass +-10 %.

robot:
  name: single-link elastic-joint arm
  convention: origin-axis
  # The joint axis is z; gravity acts along -y, the link hangs along -y at q = 0, so that
  # G(q) = m g lc sin(q) as in the model above.
  gravity: [0.0, -9.81, 0.0]
  links:
    - name: link
      joint:
        type: revolute
        origin: {xyz: [0.0, 0.0, 0.0]}
        axis: [0.0, 0.0, 1.0]
        stiffness: {nominal: 100.0, min: 80.0, max: 120.0}
        rotor_inertia: 0.5
      mass: {nominal: 1.0, min: 0.9, max: 1.1}
      com: [0.0, -0.5, 0.0]            # lc = 0.5 m along the link (-y)
      # slender rod along y: Ixx = Izz = m L^2 / 12, Iyy = 0
      inertia: {xx: 0.08333333333333333, yy: 0.0, zz: 0.08333333333333333}

controller:
  structure: robust-only
  link_acceleration: measured
  # Illustrative gains: subsystem 1 with natural frequency 2 rad/s, subsystem 2 with
  # 5 rad/s, both critically damped.
  L11: [4.0]
  L21: [4.0]
  L12: [25.0]
  L22: [10.0]
  eps1: 1.0
  eps2: 1.0
  Q1: identity
  Q2: identity
  setpoint: [pi/2]                  # link horizontal: the largest gravity torque
  rho1: auto
  rho2: auto
  region:
    initial:
      q_error: [0.2]
      dq: [0.0]
      deflection: [0.0]
      dtheta: [0.0]
    operating:
      z_radius: 5.0

verification:
  seed: 1
  horizon: 10.0
