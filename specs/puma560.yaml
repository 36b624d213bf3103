# Unimation PUMA 560, a spatial 6-DOF arm, as an elastic-joint robot (Spong's model).
#
# Sources of the numbers (standard Denavit-Hartenberg convention, SI units):
#   [CA94] P. Corke and B. Armstrong-Helouvry, "A search for consensus among model parameters
#          reported for the PUMA 560 robot", Proc. IEEE ICRA, San Diego, 1994, pp. 1608-1613:
#          kinematics (a, d, alpha), link masses, centres of mass, inertia tensors about the
#          centre of mass, motor (armature) inertias Jm and gear ratios G. These are the values
#          of the Puma560 model of Corke's Robotics Toolbox (MATLAB mdl_puma560, Python
#          roboticstoolbox.models.DH.Puma560), which cites [CA94].
#   [AKB86] B. Armstrong, O. Khatib and J. Burdick, "The explicit dynamic model and inertial
#          parameters of the PUMA 560 arm", Proc. IEEE ICRA 1986, pp. 510-518: the original
#          measurements [CA94] builds on (masses, inertias, motor inertias).
#
# Rotor inertia: J_i = Jm_i * G_i^2, the motor armature inertia reflected through the gear
# ratio (values of [CA94]: Jm = 200e-6 kg m^2 for joints 1-3, 33e-6 for joints 4-6;
# G = -62.6111, 107.815, -53.7063, 76.0364, 71.923, 76.686). This is exactly the "rotor
# inertia about its own axis" of Spong's model; the toolbox adds the same term to the
# diagonal of its rigid-arm inertia matrix.
#
# Joint stiffness: ASSUMED. No published joint-stiffness set for the PUMA 560 was found in
# the sources consulted; the values below are round numbers of the order found for geared
# industrial arms of this size, with +-10 % uncertainty. Note: link 6's inertia about its
# axis is tiny (4e-5 kg m^2), so the link-side wrist modes are fast (sqrt(K6/D66) is about
# 3500 rad/s at the nominal K6); a simulator needs a stiff-capable integrator or small steps.
#
# Departures from the published data, each dynamically harmless or flagged:
#   * links[0].mass: [CA94] gives m1 = 0 (Armstrong found no value; with the centre of mass
#     on the joint-1 axis it does not enter the dynamics). The spec requires mass > 0, so a
#     placeholder 1e-3 kg at the published centre of mass (the origin of frame 1, on the
#     joint-1 axis) is used: it changes neither D, C nor G.
#   * links[0].inertia: [CA94] gives (Ixx, Iyy, Izz) = (0, 0.35, 0). Link 1 only rotates about
#     its frame-1 y axis (= z0), so only Iyy enters D; (0, 0.35, 0) violates the triangle
#     inequality, so Ixx = Izz = 0.175 (the smallest equal pair that makes the tensor physical)
#     are used. D, C, G are unchanged.
#   * links[2].inertia.zz: [CA94] gives (0.066, 0.086, 0.0125), which violates the triangle
#     inequality Iyy <= Ixx + Izz (0.086 > 0.0785): no rigid body has these moments. Izz is
#     raised to 0.020, the smallest value that makes the tensor physical. This changes D by at
#     most 0.0075 kg m^2 (entries coupling joints 4-6); tests/test_model.py evaluates the model
#     with the published 0.0125 (through params) when it compares with the toolbox.
#   * d1 = 0 as in [CA94] (the toolbox's later versions put the base at d1 = 0.672 m, the
#     height of the shoulder above the mounting surface; a translation along the joint-1 axis
#     changes neither D, C nor G).
format: fjm-verify/spec/1
name: puma560
description: >
  PUMA 560 with the kinematic and inertial parameters of Corke & Armstrong-Helouvry (1994),
  reflected motor inertias as rotor inertias, assumed joint stiffnesses (+-10 %) and a
  +-10 % uncertain link-6 mass. The controller gains are illustrative, not a tuned design.

robot:
  name: Unimation PUMA 560 (standard DH, Corke & Armstrong-Helouvry 1994)
  convention: dh
  gravity: [0.0, 0.0, -9.81]        # z0 points up
  links:
    - name: link 1 (waist)
      joint:
        type: revolute
        dh: {a: 0.0, alpha: 1.5707963267948966, d: 0.0}      # alpha1 = pi/2 [CA94]
        stiffness: {nominal: 10000.0, min: 9000.0, max: 11000.0}    # assumed
        rotor_inertia: 0.78403        # 200e-6 * 62.6111^2 [CA94]
      mass: 1.0e-3                    # placeholder, see header (m1 = 0 in [CA94])
      com: [0.0, 0.0, 0.0]            # [CA94]
      inertia: {xx: 0.175, yy: 0.35, zz: 0.175}     # Iyy [CA94]; Ixx, Izz see header
    - name: link 2 (shoulder)
      joint:
        type: revolute
        dh: {a: 0.4318, alpha: 0.0, d: 0.0}                   # [CA94]
        stiffness: {nominal: 10000.0, min: 9000.0, max: 11000.0}    # assumed
        rotor_inertia: 2.32481        # 200e-6 * 107.815^2 [CA94]
      mass: 17.4                      # [CA94]
      com: [-0.3638, 0.006, 0.2275]   # [CA94]
      inertia: {xx: 0.13, yy: 0.524, zz: 0.539}     # [CA94]
    - name: link 3 (elbow)
      joint:
        type: revolute
        dh: {a: 0.0203, alpha: -1.5707963267948966, d: 0.15005}   # [CA94]
        stiffness: {nominal: 5000.0, min: 4500.0, max: 5500.0}      # assumed
        rotor_inertia: 0.57687        # 200e-6 * 53.7063^2 [CA94]
      mass: 4.8                       # [CA94]
      com: [-0.0203, -0.0141, 0.070]  # [CA94]
      inertia: {xx: 0.066, yy: 0.086, zz: 0.020}    # [CA94] except zz, see header
    - name: link 4 (wrist roll)
      joint:
        type: revolute
        dh: {a: 0.0, alpha: 1.5707963267948966, d: 0.4318}    # [CA94]
        stiffness: {nominal: 500.0, min: 450.0, max: 550.0}         # assumed
        rotor_inertia: 0.19079        # 33e-6 * 76.0364^2 [CA94]
      mass: 0.82                      # [CA94]
      com: [0.0, 0.019, 0.0]          # [CA94]
      inertia: {xx: 1.8e-3, yy: 1.3e-3, zz: 1.8e-3}  # [CA94]
    - name: link 5 (wrist pitch)
      joint:
        type: revolute
        dh: {a: 0.0, alpha: -1.5707963267948966, d: 0.0}      # [CA94]
        stiffness: {nominal: 500.0, min: 450.0, max: 550.0}         # assumed
        rotor_inertia: 0.17071        # 33e-6 * 71.923^2 [CA94]
      mass: 0.34                      # [CA94]
      com: [0.0, 0.0, 0.0]            # [CA94]
      inertia: {xx: 0.3e-3, yy: 0.4e-3, zz: 0.3e-3}  # [CA94]
    - name: link 6 (flange)
      joint:
        type: revolute
        dh: {a: 0.0, alpha: 0.0, d: 0.0}                      # [CA94]
        stiffness: {nominal: 500.0, min: 450.0, max: 550.0}         # assumed
        rotor_inertia: 0.19406        # 33e-6 * 76.686^2 [CA94]
      mass: {nominal: 0.09, min: 0.081, max: 0.099}   # 0.09 [CA94], +-10 % (payload) assumed
      com: [0.0, 0.0, 0.032]          # [CA94]
      inertia: {xx: 0.15e-3, yy: 0.15e-3, zz: 0.04e-3}  # [CA94]

controller:
  structure: robust-only
  link_acceleration: nominal-model
  # Illustrative diagonal gains (natural frequency 5 rad/s, damping 1 for subsystem 1;
  # 10 rad/s, damping 1 for subsystem 2); not a tuned design.
  L11: [25.0, 25.0, 25.0, 25.0, 25.0, 25.0]
  L21: [10.0, 10.0, 10.0, 10.0, 10.0, 10.0]
  L12: [100.0, 100.0, 100.0, 100.0, 100.0, 100.0]
  L22: [20.0, 20.0, 20.0, 20.0, 20.0, 20.0]
  eps1: 1.0
  eps2: 1.0
  Q1: identity
  Q2: identity
  setpoint: [0.0, pi/4, pi, 0.0, pi/4, 0.0]      # the toolbox's nominal pose qn
  rho1: auto
  rho2: auto
  region:
    initial:
      q_error: [0.1, 0.1, 0.1, 0.1, 0.1, 0.1]
      dq: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
      deflection: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
      dtheta: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    operating:
      z_radius: 1.0

verification:
  seed: 1
  horizon: 5.0
