# The illustrative example of the seed paper, section V (2-link flexible revolute-joint arm,
# Fig. 1), transcribed from the text. Equation numbers are the paper's.
format: fjm-verify/spec/1
name: seed_2link
description: >
  Seed paper, section V: planar 2-link arm with elastic joints, masses and stiffnesses varying
  as 1 + 0.2 sin t, controller gains and Q1 = Q2 = I as printed. The paper gives nominal
  stiffness 0.5 and nominal rotor inertia 0.25 while the true values lie in [0.8, 1.2] and at
  0.5: its nominal model is deliberately off ('biased').

constants:
  # Numbers of section V, used by the bounding function rho1 of (65)-(67) below.
  m_max: 1.2          # m1, m2 <= 1.2
  l1: 1.0
  l2: 0.5             # link-2 centre-of-mass distance, as (61) uses it
  lc1: 0.5            # NOT given in the paper; chosen as half of l1
  I1: 1.0
  I2: 1.0
  g: 1.0
  K_max: 1.2          # K1, K2 <= 1.2
  Kbar_inv: 2.0       # ||Kbar^-1|| with Kbar = diag(0.5, 0.5)
  L111: 1.0
  L112: 1.0
  L211: 2.0
  L212: 2.0
  qd2: pi
  qd4: 0.0
  # (61) and (63) at the largest masses
  a11: m_max*l1*l2
  a12: m_max*(l1**2 + l2**2) + m_max*lc1**2 + I1 + I2
  a22: m_max*l2**2 + I2
  g11: (m_max*lc1 + m_max*l1)*g
  g12: m_max*l2*g
  # (67); the scan prints the squared position error twice in (66): the second of each
  # pair is read as the squared velocity error (see docs/seed-errata.md).
  t11: Kbar_inv*(0.25*(2*a11 + a12)*(L111 + L211) + 0.25*(a11 + a22)*(L112 + L212) + g11 + g12 + K_max/4 + K_max*qd2)
  t21: Kbar_inv*((2*a11 + a12)*L111 + K_max)
  t31: Kbar_inv*((2*a11 + a12)*L211 + a11)
  t41: Kbar_inv*((a11 + a22)*L112)
  t51: Kbar_inv*((a11 + a22)*L212 + 2*a11)
  t12: Kbar_inv*(g12 + K_max/4 + K_max*qd4 + 0.25*(a11 + a22)*(L111 + L211) + 0.25*a22*(L112 + L212))
  t22: Kbar_inv*((a11 + a22)*L111)
  t32: Kbar_inv*((a11 + a22)*L211 + a11)
  t42: Kbar_inv*(a22*L112 + K_max)
  t52: Kbar_inv*(a22*L212)

robot:
  name: seed paper 2-link flexible-joint arm (Fig. 1)
  convention: origin-axis
  # g = 1 along +x of the base frame: q = (0, 0) hangs down, q = (pi, 0) is upright, which
  # gives the gravity vector of (63).
  gravity: [1.0, 0.0, 0.0]
  links:
    - name: link 1
      joint:
        type: revolute
        origin: {xyz: [0, 0, 0]}
        axis: [0, 0, 1]
        stiffness: {nominal: 0.5, min: 0.8, max: 1.2, variation: 1 + 0.2*sin(t), rate: 0.2, biased: true}
        rotor_inertia: {nominal: 0.25, min: 0.5, max: 0.5, biased: true}
      mass: {nominal: 1.0, min: 0.8, max: 1.2, variation: 1 + 0.2*sin(t), rate: 0.2}
      com: [0.5, 0, 0]          # lc1 (not given in the paper)
      # I1 = 1 about the joint axis (z); a slender link: Ixx = 0, Iyy = Izz.
      inertia: {xx: 0.0, yy: 1.0, zz: 1.0}
    - name: link 2
      joint:
        type: revolute
        origin: {xyz: [1.0, 0, 0]}   # l1 = 1
        axis: [0, 0, 1]
        stiffness: {nominal: 0.5, min: 0.8, max: 1.2, variation: 1 + 0.2*sin(t), rate: 0.2, biased: true}
        rotor_inertia: {nominal: 0.25, min: 0.5, max: 0.5, biased: true}
      mass: {nominal: 1.0, min: 0.8, max: 1.2, variation: 1 + 0.2*sin(t), rate: 0.2}
      com: [0.5, 0, 0]          # l2 = 0.5, the centre-of-mass distance of (61)
      inertia: {xx: 0.0, yy: 1.0, zz: 1.0}

controller:
  structure: robust-only          # the paper's u1 (23) and u (36) as printed
  link_acceleration: measured     # the analysis assumes the true link acceleration
  L11: [1.0, 1.0]                 # L111, L112
  L21: [2.0, 2.0]                 # L211, L212
  L12: [1.0, 1.0]                 # L121, L122
  L22: [2.0, 2.0]                 # L221, L222
  eps1: 150.0
  eps2: 150.0
  Q1: identity
  Q2: identity
  setpoint: [pi, 0.0]             # q_d = (pi, 0), the upright position
  rho1:
    # (65)-(67)
    expression: >-
      sqrt((t11 + t21*e1**2 + t31*de1**2 + t41*e2**2 + t51*de2**2)**2
      + (t12 + t22*e1**2 + t32*de1**2 + t42*e2**2 + t52*de2**2)**2)
  # The paper does not state rho2. 'auto' (a bound over the whole operating ball ||z|| <= 10)
  # comes out near 500 + 1e7 ||z||^4: at the initial states it asks for motor torques of
  # 1e9-1e10 and a boundary layer no integrator (ours or scipy's Radau) resolves, nor any
  # digital controller. The constant 60 is the choice of `trajectory_rho2` (docs/simulation.md):
  # it dominates ||h2||/(1 + lambda_E2) along the simulated motion (largest seen: about 8),
  # NOT over the operating set, so the check bounding-rho2 fails, and says by how much.
  rho2: {norm_polynomial: [60.0]}
  region:
    # The paper does not state the initial state; the arm starts at rest anywhere within
    # 0.5 rad of the upright position, springs holding gravity (nominal model,
    # K̄⁻¹Ḡ(q), as every initial set: docs/spec-format.md).
    initial:
      q_error: [0.5, 0.5]
      dq: [0.0, 0.0]
      deflection: [0.0, 0.0]
      dtheta: [0.0, 0.0]
    operating:
      z_radius: 10.0

verification:
  seed: 1
  horizon: 20.0
