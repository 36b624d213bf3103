# A design the theorem certifies: the single-link elastic-joint arm of single_link.yaml with
# a soft spring, the computed-torque + robust structure, and Q2 chosen to satisfy (54).
#
# THE NUMBERS ARE ILLUSTRATIVE (see single_link.yaml): a uniform slender rod of 1 m and 1 kg
# (lc = 0.5 m, Izz = m L^2 / 12), a soft joint of 1 N m/rad +-10 %, a reflected rotor inertia
# of 0.5 kg m^2, the mass uncertain by +-10 %. Why these choices:
#   - rho_k = ||P1 [0; I]|| max ||D^-1 K|| grows with the stiffness; (54) needs
#     lam_min(Q1) lam_min(Q2) > rho_k^2, so a stiff joint needs a very large Q2 (see
#     single_link.yaml, which the tool rejects for that reason);
#   - the computed-torque structure cancels gravity and the spring's static load with the
#     nominal model, so the robust terms bound only the residual and z = 0 is (nearly) the
#     equilibrium (the robust-only structure leaves a large offset in Z3 = theta - u1);
#   - the guaranteed ball must stay inside the operating set on which rho1, rho2 were
#     verified, which bounds the initial set;
#   - eps1 = 1, eps2 = 2 (not thinner): the boundary-layer gain rho2^2/eps2 sets the fastest
#     closed-loop mode. With eps1 = 0.5, eps2 = 0.2 the analysis certified too, but the loop
#     was so stiff that no simulation resolved it within the step budget (and no digital
#     controller could realise it); the wider layers cost a larger ball, so the operating
#     set grows to ||z|| <= 12 to contain it.
format: fjm-verify/spec/1
name: single_link_ct
description: >
  Single-link elastic-joint arm (illustrative numbers), soft joint K = 1 N m/rad +-10 %,
  mass +-10 %, computed torque + robust control; a design that satisfies Theorem 1 on its
  operating set.

robot:
  name: single-link elastic-joint arm, soft joint
  convention: origin-axis
  # The joint axis is z; gravity acts along -y, the link hangs along -y at q = 0.
  gravity: [0.0, -9.81, 0.0]
  links:
    - name: link
      joint:
        type: revolute
        origin: {xyz: [0.0, 0.0, 0.0]}
        axis: [0.0, 0.0, 1.0]
        stiffness: {nominal: 1.0, min: 0.9, max: 1.1}
        rotor_inertia: 0.5
      mass: {nominal: 1.0, min: 0.9, max: 1.1}
      com: [0.0, -0.5, 0.0]            # lc = 0.5 m along the link (-y)
      inertia: {xx: 0.08333333333333333, yy: 0.0, zz: 0.08333333333333333}

controller:
  structure: computed-torque+robust
  link_acceleration: measured
  L11: [1.0]
  L21: [2.0]
  L12: [25.0]
  L22: [10.0]
  eps1: 1.0
  eps2: 2.0
  Q1: identity
  Q2: [8.0, 8.0]                    # lam_min(Q2) = 8 > rho_k^2 / lam_min(Q1)
  setpoint: [0.5]                   # 0.5 rad from hanging
  rho1: auto
  rho2: auto
  region:
    initial:
      q_error: [0.05]
      dq: [0.0]
      deflection: [0.0]
      dtheta: [0.0]
    operating:
      z_radius: 12.0

verification:
  seed: 1
  horizon: 10.0
