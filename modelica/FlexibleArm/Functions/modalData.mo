within FlexibleArm.Functions;
function modalData "Mass-normalised tip deflection phi_k(L) and hub coupling c_k of every clamped mode"
  input Integer n "number of modes";
  input Real lambda[n] "roots beta L";
  input Real L "link length, m";
  input Real rho_l "linear density, kg/m";
  input Real m_tip "payload mass, kg";
  input Real J_tip "payload inertia about its centre, kg.m2";
  input Integer what "1: phi_k(L), 1/sqrt(kg); 2: c_k, sqrt(kg).m";
  output Real values[n];
protected
  constant Integer intervals = 2000 "Simpson intervals on [0, lambda]";
  Real mu, j, beta, c, d, r2a, r2b, r3a, r3b, du, u, w, phi, mass, moment, tip, slope, scale;
algorithm
  mu := m_tip/(rho_l*L);
  j := J_tip/(rho_l*L^3);
  // every loop variable is defined before the loops (rumoca requires it)
  beta := 0;
  c := 0;
  d := 0;
  r2a := 0;
  r2b := 0;
  r3a := 0;
  r3b := 0;
  du := 0;
  u := 0;
  w := 0;
  phi := 0;
  mass := 0;
  moment := 0;
  tip := 0;
  slope := 0;
  scale := 0;
  values := zeros(n);
  for k in 1:n loop
    beta := lambda[k]/L;
    (r2a, r2b, r3a, r3b) := tipConditions(lambda[k], mu, j);
    // null vector of [[r2a, r2b], [r3a, r3b]], from its larger row
    if abs(r2a) + abs(r2b) > abs(r3a) + abs(r3b) then
      c := r2b;
      d := -r2a;
    else
      c := r3b;
      d := -r3a;
    end if;
    // rho_l int phi^2 dx and rho_l int x phi dx by Simpson's rule in u
    du := lambda[k]/intervals;
    mass := 0;
    moment := 0;
    for i in 0:intervals loop
      u := i*du;
      w := if i == 0 or i == intervals then 1 else (if mod(i, 2) == 1 then 4 else 2);
      phi := modeShape(u, lambda[k], c, d, 0);
      mass := mass + w*phi^2;
      moment := moment + w*u*phi;
    end for;
    mass := rho_l/beta*mass*du/3;
    moment := rho_l/beta^2*moment*du/3;
    tip := modeShape(lambda[k], lambda[k], c, d, 0);
    slope := beta*modeShape(lambda[k], lambda[k], c, d, 1);
    // sign convention: phi_k(L) >= 0
    scale := (if tip < 0 then -1 else 1)/sqrt(mass + m_tip*tip^2 + J_tip*slope^2);
    if what == 1 then
      values[k] := scale*tip;
    else
      values[k] := scale*(moment + m_tip*L*tip + J_tip*slope);
    end if;
  end for;
end modalData;
