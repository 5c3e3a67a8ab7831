within FlexibleArm;
model Arm "Flexible link clamped to a motor hub, payload at the tip (assumed modes, Euler-Bernoulli)"
  parameter Real L(unit = "m", min = 1e-3) = 0.48 "link length";
  parameter Real d(unit = "m", min = 1e-5) = 0.005 "rod diameter (area moment pi d^4/64)";
  parameter Real rho_l(unit = "kg/m", min = 1e-6) = 0.45 "linear mass density of the link";
  parameter Real E(unit = "Pa", min = 1e3) = 7.0e10 "Young's modulus of the link";
  parameter Real J_hub(unit = "kg.m2", min = 0) = 0.17 "hub (joint) inertia";
  parameter Real m_tip(unit = "kg", min = 0) = 0.1 "payload mass at the tip";
  parameter Real J_tip(unit = "kg.m2", min = 0) = 0.021 "payload inertia about its own centre";
  parameter Real zeta(unit = "1", min = 0, max = 1) = 0.01 "modal damping ratio of every elastic (clamped) mode";
  parameter Real b_hub(unit = "N.m.s/rad", min = 0) = 0 "viscous friction at the hub";
  parameter Real hub_coulomb(unit = "N.m", min = 0) = 0
    "Coulomb friction torque at the hub, hub_coulomb tanh(hub_speed / coulomb_speed) (0: none)";
  parameter Real coulomb_speed(unit = "rad/s", min = 1e-6) = 0.01
    "hub speed over which the Coulomb friction turns (its tanh's scale)";
  parameter Real tau_max(unit = "N.m", min = 0) = 0
    "the motor's torque limit: it applies tau + tau_dist saturated at +-tau_max (0: no limit)";
  parameter Integer n_modes(min = 1, max = 8) = 3 "number of elastic modes";

  // modal data, computed from the physical parameters
  parameter Real EI(unit = "N.m2") = E*Modelica_pi*d^4/64 "bending stiffness";
  parameter Real J_t(unit = "kg.m2") = J_hub + rho_l*L^3/3 + m_tip*L^2 + J_tip "rigid inertia about the hub axis";
  parameter Real lambda[n_modes] = Functions.clampedRoots(n_modes, m_tip/(rho_l*L), J_tip/(rho_l*L^3))
    "roots beta_k L of the clamped frequency equation";
  parameter Real omega[n_modes](each unit = "rad/s") = (lambda/L).^2*sqrt(EI/rho_l)
    "natural frequencies of the link clamped at the hub";
  parameter Real phi_tip[n_modes] = Functions.modalData(n_modes, lambda, L, rho_l, m_tip, J_tip, 1)
    "mass-normalised tip deflection phi_k(L) of each mode";
  parameter Real c[n_modes] = Functions.modalData(n_modes, lambda, L, rho_l, m_tip, J_tip, 2)
    "coupling of each mode with the hub rotation";
  parameter Real tip_accel_per_torque(unit = "rad/(N.m.s2)") = (1 - phi_tip*c/L)/(J_t - c*c)
    "tip angular acceleration per N.m of tau from rest: the first Markov parameter of the tip velocity";
  parameter Real hub_accel_per_torque(unit = "rad/(N.m.s2)") = 1/(J_t - c*c)
    "hub angular acceleration per N.m of tau from rest: the first Markov parameter of the hub velocity";

  input Real tau(unit = "N.m", start = 0) "motor torque on the hub";
  input Real tau_dist(unit = "N.m", start = 0) "disturbance torque on the hub, added to tau";
  output Real tip_angle(unit = "rad") "endpoint angle seen from the hub axis, theta + w(L)/L";
  output Real hub_angle(unit = "rad") "hub angle theta (joint encoder)";
  output Real hub_speed(unit = "rad/s") "hub angular velocity";
  output Real tip_deflection(unit = "m") "elastic tip deflection w(L)";

  Real theta(unit = "rad", start = 0, fixed = true) "hub angle";
  Real w(unit = "rad/s", start = 0, fixed = true) "hub angular velocity";
  Real q[n_modes](each start = 0, each fixed = true) "modal coordinates of the deflection";
  Real qd[n_modes](each start = 0, each fixed = true) "modal velocities";
  Real alpha(unit = "rad/s2") "hub angular acceleration";
  Real tau_motor(unit = "N.m") "torque the motor applies: tau + tau_dist, saturated at +-tau_max if tau_max > 0";
  Real tau_friction(unit = "N.m") "friction torque at the hub, viscous and Coulomb";
protected
  constant Real Modelica_pi = 3.14159265358979323846;
equation
  der(theta) = w;
  der(q) = qd;
  der(w) = alpha;
  tau_motor = if tau_max > 0 then min(max(tau + tau_dist, -tau_max), tau_max) else tau + tau_dist;
  tau_friction = b_hub*w + hub_coulomb*tanh(w/coulomb_speed);
  // Lagrange's equations, M x'' + D x' + K x = e_0 (tau_motor - Coulomb friction) with M = [[J_t, c'], [c, I]]:
  //   J_t alpha + sum_k c_k qd_k'                              = tau_motor - tau_friction
  //   c_k alpha + qd_k' + 2 zeta omega_k qd_k + omega_k^2 q_k  = 0
  // solved for the accelerations (the second row substituted into the first):
  (J_t - c*c)*alpha = tau_motor - tau_friction + sum(c[k]*(2*zeta*omega[k]*qd[k] + omega[k]^2*q[k]) for k in 1:n_modes);
  for k in 1:n_modes loop
    der(qd[k]) = -c[k]*alpha - 2*zeta*omega[k]*qd[k] - omega[k]^2*q[k];
  end for;
  hub_angle = theta;
  hub_speed = w;
  tip_deflection = phi_tip*q;
  tip_angle = theta + tip_deflection/L;
  annotation (
    experiment(StartTime = 0, StopTime = 6, Interval = 0.001),
    Documentation(info = "<html>
<p>Hub angle theta and n_modes elastic coordinates q_k of the link's deflection
relative to the rotating hub frame, w(x,t) = sum phi_k(x) q_k(t). The shape
functions phi_k are the exact eigenfunctions of the link clamped at the hub
and carrying the payload (see <a href=\"modelica://FlexibleArm.Functions\">Functions</a>),
mass-normalised:</p>
<pre>
rho_l int phi_j phi_k dx + m_tip phi_j(L) phi_k(L) + J_tip phi_j'(L) phi_k'(L) = delta_jk
EI int phi_j'' phi_k'' dx = omega_k^2 delta_jk
</pre>
<p>Lagrange's equations for (theta, q):</p>
<pre>
J_t theta'' + sum_k c_k q_k''                               = tau_motor - b_hub theta' - hub_coulomb tanh(theta' / coulomb_speed)
c_k theta'' + q_k'' + 2 zeta omega_k q_k' + omega_k^2 q_k   = 0
tau_motor = tau + tau_dist, saturated at +-tau_max when tau_max > 0
J_t = J_hub + rho_l L^3/3 + m_tip L^2 + J_tip
c_k = rho_l int x phi_k dx + m_tip L phi_k(L) + J_tip phi_k'(L)
</pre>
<p>Outputs: tip_deflection = sum phi_k(L) q_k, tip_angle = theta + tip_deflection/L.
Because the shape functions are the clamped eigenfunctions, the zeros of
tau to hub_angle are exact for every n_modes; the poles converge from above
as modes are added. Defaults: Table 1 of Dong et al., E = 70 GPa.</p>
</html>"));
end Arm;
